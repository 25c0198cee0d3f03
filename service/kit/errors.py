"""Domain errors and their one conversion to RFC 9457 ``application/problem+json``.

Code below the routes raises :class:`ServiceError` subclasses (never ``HTTPException``);
:func:`install_error_handlers` turns them, FastAPI's validation errors and Starlette's HTTP
errors into problem documents. ``type`` is a relative URI ``/problems/<slug>`` documented in
docs/api.md.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from typing import Any, Self

import orjson
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.responses import Response
from starlette.routing import Match

PROBLEM_MEDIA_TYPE = "application/problem+json"
logger = logging.getLogger("service.errors")  # its name from before the move into kit/


class ServiceError(Exception):
    """Base of every error the service reports to a client."""

    status = 500
    slug = "internal-error"
    title = "Internal server error"

    def __init__(
        self,
        detail: str,
        *,
        errors: Sequence[dict[str, Any]] | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(detail)
        self.detail = detail
        self.errors = list(errors) if errors is not None else None
        self.headers = headers

    @classmethod
    def at(
        cls,
        loc: Sequence[str | int],
        message: str,
        *,
        error_type: str = "value_error",
        **extra: Any,
    ) -> Self:
        """This error with one entry in ``errors``, naming the field at ``loc``.

        ``loc`` starts with where the value came from: ``("body", "workspace_box", "min")``,
        ``("query", "nz")``, ``("path", "robot_id")``; ``extra`` adds keys to the entry (an
        upload's ``line``).
        """
        return cls(message, errors=[problem_entry(loc, message, error_type=error_type, **extra)])


class BadRequest(ServiceError):
    status = 400
    slug = "bad-request"
    title = "Bad request"


class MalformedJSON(BadRequest):
    slug = "malformed-json"
    title = "Malformed JSON"


class Unauthenticated(ServiceError):
    status = 401
    slug = "unauthenticated"
    title = "Missing or invalid token"

    def __init__(self, detail: str) -> None:
        super().__init__(detail, headers={"WWW-Authenticate": "Bearer"})


class Forbidden(ServiceError):
    status = 403
    slug = "insufficient-scope"
    title = "The token's scope does not allow this"


class NotFound(ServiceError):
    status = 404
    slug = "not-found"
    title = "Not found"


class Conflict(ServiceError):
    status = 409
    slug = "conflict"
    title = "Conflict"


class PayloadTooLarge(ServiceError):
    status = 413
    slug = "payload-too-large"
    title = "Request too large"


class InvalidInput(ServiceError):
    """A value that passed the schema but that the domain rejects (e.g. coinciding anchors)."""

    status = 422
    slug = "validation-error"
    title = "Invalid request"


class UnsupportedMediaType(ServiceError):
    status = 415
    slug = "unsupported-media-type"
    title = "Unsupported media type"


class Unavailable(ServiceError):
    status = 503
    slug = "unavailable"
    title = "Service unavailable"


class DeadlineExceeded(ServiceError):
    """The computation of a request ran past ``CDPR_REQUEST_DEADLINE_SECONDS`` and was stopped."""

    status = 504
    slug = "deadline-exceeded"
    title = "The computation took longer than the request deadline"


_FIELD_IN_MESSAGE = re.compile(r"`([A-Za-z_][A-Za-z0-9_.\[\]]*)`")


# numpy's repr of a scalar (``np.float64(100.0)``, ``np.int64(3)``), as a core message may
# show it (`got {value!r}`): a client reads the plain number.
_NUMPY_SCALAR = re.compile(r"\bnp\.(?:float|int|uint|bool_?|complex)\d*\(([^()]*)\)")


def plain_numbers(text: str) -> str:
    """``"got [np.float64(100.0), np.float64(100.0)]"`` -> ``"got [100.0, 100.0]"``."""
    return _NUMPY_SCALAR.sub(r"\1", text)


def invalid_from_value_error(
    error: ValueError, *, prefix: Sequence[str | int] = ("body",), default_field: str | None = None
) -> InvalidInput:
    """Turn a ``cdpr`` ValueError ("`field` must …") into a 422 naming that field."""
    message = plain_numbers(str(error))
    match = _FIELD_IN_MESSAGE.search(message)
    field = match.group(1) if match else default_field
    loc: list[str | int] = list(prefix)
    if field:
        loc.extend(field.replace("[", ".").replace("]", "").split("."))
    return InvalidInput.at(loc, message)


def problem_entry(
    loc: Sequence[str | int], message: str, *, error_type: str = "value_error", **extra: Any
) -> dict[str, Any]:
    """One entry of a problem's ``errors``: ``loc``, the ``field`` it names, ``message``,
    ``type`` (and any ``extra`` keys)."""
    return {
        "loc": list(loc),
        "field": field_name(loc),
        "message": message,
        "type": error_type,
        **extra,
    }


def field_name(loc: Sequence[Any]) -> str:
    """``("body", "poses", 0, 1)`` -> ``"poses[0][1]"``; the location without its source."""
    parts = list(loc)
    if parts and parts[0] in ("body", "query", "path", "header"):
        parts = parts[1:]
    text = ""
    for part in parts:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += ("." if text else "") + str(part)
    return text or (str(loc[0]) if loc else "")


def problem_response(
    *,
    status: int,
    title: str,
    detail: str,
    slug: str | None,
    instance: str | None = None,
    errors: list[dict[str, Any]] | None = None,
    headers: dict[str, str] | None = None,
    extensions: dict[str, Any] | None = None,
) -> Response:
    body: dict[str, Any] = {
        "type": f"/problems/{slug}" if slug else "about:blank",
        "title": title,
        "status": status,
        "detail": plain_numbers(detail),
    }
    if instance:
        body["instance"] = instance
    if errors is not None:
        body["errors"] = [
            {**entry, "message": plain_numbers(entry["message"])}
            if isinstance(entry.get("message"), str)
            else entry
            for entry in errors
        ]
    if extensions:
        body.update(extensions)
    return Response(
        orjson.dumps(body), status_code=status, media_type=PROBLEM_MEDIA_TYPE, headers=headers
    )


def _validation_errors(exc: RequestValidationError) -> tuple[list[dict[str, Any]], bool]:
    entries: list[dict[str, Any]] = []
    malformed = False
    for error in exc.errors():
        loc = list(error.get("loc", ()))
        kind = str(error.get("type", "value_error"))
        if kind == "json_invalid":
            malformed = True
            position = loc[1] if len(loc) > 1 else None
            ctx = error.get("ctx") or {}
            message = f"invalid JSON at position {position}: {ctx.get('error', 'decode error')}"
            entries.append({"loc": ["body"], "field": "body", "message": message, "type": kind})
            continue
        entries.append(
            {
                "loc": loc,
                "field": field_name(loc),
                "message": str(error.get("msg", "invalid value")),
                "type": kind,
            }
        )
    return entries, malformed


def _allowed_methods(request: Request) -> list[str]:
    """Every method some route answers on this path (Starlette names only one route's)."""
    allowed = []
    for method in ("GET", "POST", "PUT", "PATCH", "DELETE"):
        scope = {**request.scope, "method": method}
        if any(route.matches(scope)[0] == Match.FULL for route in request.app.router.routes):
            allowed.append(method)
    return allowed


class HTTPProblem(ServiceError):
    """A plain HTTP error of the framework (unknown route, method not allowed, …)."""

    def __init__(
        self,
        *,
        status: int,
        title: str,
        slug: str | None,
        detail: str,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(detail, headers=headers)
        self.status, self.title, self.slug_or_none = status, title, slug


def _from_validation(request: Request, exc: RequestValidationError) -> ServiceError:
    entries, malformed = _validation_errors(exc)
    content_type = request.headers.get("content-type", "")
    body_not_json = any(
        e["loc"] == ["body"] and e["type"] == "model_attributes_type" for e in entries
    )
    if body_not_json and "json" not in content_type:
        got = f"got {content_type!r}" if content_type else "there was no Content-Type"
        return UnsupportedMediaType(
            f"send the body as JSON with `Content-Type: application/json` ({got})"
        )
    if malformed:
        return MalformedJSON("the request body is not valid JSON", errors=entries)
    fields = ", ".join(sorted({e["field"] for e in entries}))
    return InvalidInput(f"invalid fields: {fields}", errors=entries)


def _from_http(request: Request, exc: StarletteHTTPException) -> ServiceError:
    status = exc.status_code
    title = {
        404: "Not found",
        405: "Method not allowed",
        408: "Request timeout",
        413: "Request too large",
    }.get(status, "HTTP error")
    headers = dict(getattr(exc, "headers", None) or {})
    if status == 405:
        headers["Allow"] = ", ".join(_allowed_methods(request))
    return HTTPProblem(
        status=status,
        title=title,
        slug={413: PayloadTooLarge.slug, 400: BadRequest.slug}.get(status),
        detail=exc.detail if isinstance(exc.detail, str) else title,
        headers=headers or None,
    )


def as_service_error(request: Request, exc: Exception) -> ServiceError:
    """Every exception as a domain error (anything unexpected is a logged 500)."""
    if isinstance(exc, ServiceError):
        return exc
    if isinstance(exc, RequestValidationError):
        return _from_validation(request, exc)
    errors = getattr(exc, "errors", None)
    if isinstance(exc, StarletteHTTPException) and exc.status_code == 422 and errors:
        # service.kit.routing.BodyInvalid: validated in the parsing thread
        return _from_validation(request, RequestValidationError(errors))
    if isinstance(exc, StarletteHTTPException):
        return _from_http(request, exc)
    faulted = _from_storage(request, exc)
    if faulted is not None:
        return faulted
    logger.error(
        "unhandled error on %s %s",
        request.method,
        request.url.path,
        exc_info=(type(exc), exc, exc.__traceback__),
    )
    return ServiceError("an unexpected error occurred; it has been logged")


async def problem_handler(request: Request, exc: Exception) -> Response:
    """The one exception handler: any error -> RFC 9457 application/problem+json."""
    error = as_service_error(request, exc)
    slug = error.slug_or_none if isinstance(error, HTTPProblem) else error.slug
    return problem_response(
        status=error.status,
        title=error.title,
        detail=error.detail,
        slug=slug,
        instance=request.url.path,
        errors=error.errors,
        headers=error.headers,
    )


def install_error_handlers(app: FastAPI) -> None:
    """Route every kind of exception to :func:`problem_handler`. Database and OS errors get
    handlers of their own, so that a storage fault's 507 is the whole story (what reaches the
    catch-all ``Exception`` handler is re-raised to the server, which logs a traceback)."""
    from sqlalchemy.exc import DBAPIError

    for kind in (
        ServiceError,
        RequestValidationError,
        StarletteHTTPException,
        DBAPIError,
        OSError,
        Exception,
    ):
        app.add_exception_handler(kind, problem_handler)


# -- files-storage (issue 15): storage faults ----------------------------------------------
class StorageFull(ServiceError):
    """A write the storage could not take: a full disk, database or Redis (507)."""

    status = 507
    slug = "storage-full"
    title = "Insufficient storage"

    def __init__(self, detail: str) -> None:
        super().__init__(detail, headers={"Retry-After": "60"})


def _from_storage(request: Request, exc: Exception) -> ServiceError | None:
    """507 for a storage fault (recorded for readiness), 503 for a database that is otherwise
    unavailable (locked past the busy timeout, connection lost); None for anything else."""
    from sqlalchemy.exc import OperationalError

    from service.kit import storage

    reason = storage.storage_fault(exc)
    if reason is not None:
        storage.faults.record(reason)
        logger.warning(
            "storage full on %s %s: %s (%s); answered 507",
            request.method,
            request.url.path,
            reason,
            exc.__class__.__name__,
        )
        return StorageFull(
            f"the service's storage is full ({reason}); nothing was stored. "
            "Try again once space has been freed"
        )
    if isinstance(exc, OperationalError):
        logger.warning(
            "database unavailable on %s %s: %s; answered 503",
            request.method,
            request.url.path,
            str(exc.orig or exc).splitlines()[0][:200],
        )
        return Unavailable(
            "the database is unavailable for the moment; nothing was stored. Try again shortly",
            headers={"Retry-After": "5"},
        )
    return None
