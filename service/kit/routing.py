"""The route class of the JSON APIs: the token checked before the body is read, bodies parsed
by orjson, large bodies parsed and validated off the event loop.

orjson (about 3x faster than ``json``) rejects the non-standard literals ``NaN`` and
``Infinity``; those bodies (and any other that orjson refuses) are parsed again by ``json``,
from the body decoded as UTF-8, so that such a number is answered by a 422 naming its field,
truly malformed JSON by a 400 with the position of the error, and a body in another encoding
(a UTF-8 byte-order mark, UTF-16: RFC 8259 asks for UTF-8 without one) by a 400.

A body larger than :data:`OFF_LOOP_BYTES` has its JSON values counted first (commas and
brackets, a scan of the bytes) and is refused (413) beyond ``CDPR_MAX_BODY_VALUES``, before any
object is made: a parse makes about 80 bytes of Python objects per value (30 MB of empty
arrays took 5 s and 820 MB, then a 422), so the count bounds its memory. It is then parsed,
and validated against the route's body model, in a worker thread (``anyio.to_thread``): a
30 MB body takes about a second of CPU, which on the event loop would stall every other
request (``/healthz`` included). FastAPI then receives the validated model, which it does not
validate again.

A router whose routes need a token names the check in ``before_body`` (see :func:`json_route`):
it runs before the body is read, so a request without a valid token is answered 401 whatever
its size, and the principal it returns is kept in ``request.state.principal``.
"""

from __future__ import annotations

import functools
import gc
import json
import threading
from collections.abc import Awaitable, Callable, Coroutine, Iterator
from contextlib import contextmanager
from typing import Any, ClassVar, get_args, get_origin

import anyio.to_thread
import orjson
from fastapi.routing import APIRoute
from pydantic import BaseModel, TypeAdapter, ValidationError
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import Response

from service.kit.deps import SETTINGS

# Bodies up to this size are parsed on the event loop (a thread hop costs more than parsing).
OFF_LOOP_BYTES = 256 * 1024

BeforeBody = Callable[[Request], Awaitable[Any]]


class BodyInvalid(HTTPException):
    """The body failed its model's validation in the parsing thread; ``errors`` as FastAPI's
    (``loc`` starting with ``body``). An HTTPException, which FastAPI lets through its body
    parsing unchanged; service.kit.errors answers it as the 422 of a RequestValidationError."""

    def __init__(self, errors: list[dict[str, Any]]) -> None:
        super().__init__(422, "invalid body")
        self.errors = errors


def loads(body: bytes) -> Any:
    """JSON from a request body: UTF-8 only (no byte-order mark), NaN and Infinity parsed."""
    try:
        return orjson.loads(body)
    except orjson.JSONDecodeError:
        try:
            text = body.decode("utf-8")
        except UnicodeDecodeError as error:
            raise json.JSONDecodeError(
                f"the body is not UTF-8 ({error.reason})", "", error.start
            ) from None
        return json.loads(text)  # a BOM is a JSONDecodeError, as other malformed JSON


# A list field longer than this is validated in slices of it: each validation is one call of
# pydantic-core that holds the GIL, and the event loop waits for the GIL (at 200,000 poses one
# call holds it about 120 ms; a slice about 2 ms).
SLICE_ITEMS = 4096

_gc_lock = threading.Lock()
_gc_pausers = 0


@contextmanager
def _gc_paused() -> Iterator[None]:
    """The cyclic collector off while a large body becomes objects: parsing and validating 1M
    small lists triggers it hundreds of times, half the time of the parse (measured), all of it
    holding the GIL. The objects are not garbage; the collector is back on afterwards."""
    global _gc_pausers
    with _gc_lock:
        _gc_pausers += 1
        if _gc_pausers == 1:
            gc.disable()
    try:
        yield
    finally:
        with _gc_lock:
            _gc_pausers -= 1
            if _gc_pausers == 0:
                gc.enable()


def _sliced_lists(model: type[BaseModel], data: Any) -> dict[str, list[Any]]:
    """The long list fields of ``data`` validated slice by slice (field -> validated items);
    raises ValidationError with locations counted from the start of the list."""
    if not isinstance(data, dict):
        return {}
    done: dict[str, list[Any]] = {}
    for name, field in model.model_fields.items():
        value = data.get(field.alias or name)
        if not isinstance(value, list) or len(value) <= SLICE_ITEMS:
            continue
        adapter = _item_list_adapter(model, name)
        if adapter is None:
            continue
        items: list[Any] = []
        errors: list[dict[str, Any]] = []
        for start in range(0, len(value), SLICE_ITEMS):
            try:
                items.extend(adapter.validate_python(value[start : start + SLICE_ITEMS]))
            except ValidationError as error:
                errors.extend(
                    {**entry, "loc": (name, start + int(entry["loc"][0]), *entry["loc"][1:])}
                    for entry in error.errors(include_url=False)
                )
                if len(errors) > 100:
                    break
        if errors:
            raise BodyInvalid([{**entry, "loc": ("body", *entry["loc"])} for entry in errors])
        done[name] = items
    return done


@functools.cache
def _item_list_adapter(model: type[BaseModel], name: str) -> TypeAdapter[list[Any]] | None:
    """A validator of a slice of the list field ``name`` (None: not a plain list field, or one
    with a maximum length, which is validated whole)."""
    field = model.model_fields[name]
    if get_origin(field.annotation) is not list or not get_args(field.annotation):
        return None
    if any(getattr(meta, "max_length", None) is not None for meta in field.metadata):
        return None
    item_type = get_args(field.annotation)[0]
    return TypeAdapter(list[item_type])  # type: ignore[valid-type]


def count_values(body: bytes) -> int:
    """About how many JSON values ``body`` holds (at least; commas in strings count too)."""
    return body.count(b",") + body.count(b"[") + body.count(b"{") + 1


def _parse_and_validate(
    body: bytes, model: type[BaseModel] | None, max_values: int | None = None
) -> Any:
    if max_values is not None and (values := count_values(body)) > max_values:
        raise HTTPException(
            413,
            f"the request body holds about {values} JSON values; the limit is {max_values} "
            "(CDPR_MAX_BODY_VALUES)",
            headers={"Connection": "close"},
        )
    with _gc_paused():
        data = loads(body)
        if model is None:
            return data
        try:
            long_lists = _sliced_lists(model, data)
            # The rest of the body, with the first item of each long list in place of the list
            # (whose min_length it meets: its length has no other bound here).
            head = {
                **data,
                **{
                    model.model_fields[name].alias or name: items[:1]
                    for name, items in long_lists.items()
                },
            }
            validated = model.model_validate(head)
        except ValidationError as error:
            raise BodyInvalid(
                [
                    {**entry, "loc": ("body", *entry["loc"])}
                    for entry in error.errors(include_url=False)
                ]
            ) from None
        for name, items in long_lists.items():
            validated.__dict__[name] = items  # validated already, slice by slice
        return validated


_parsers: anyio.CapacityLimiter | None = None


def _parse_limiter() -> anyio.CapacityLimiter:
    """One large body parsed at a time: orjson holds the GIL for a whole body (about 15 ms per
    MB), and the event loop waits for the GIL behind every thread holding it, so parsing them
    one after the other bounds the loop's wait to one parse."""
    global _parsers
    if _parsers is None:
        _parsers = anyio.CapacityLimiter(1)
    return _parsers


class FastJSONRequest(Request):
    body_model: type[BaseModel] | None = None

    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            body = await self.body()
            if len(body) > OFF_LOOP_BYTES:
                self._json = await anyio.to_thread.run_sync(
                    _parse_and_validate,
                    body,
                    self.body_model,
                    SETTINGS.of(self.app).max_body_values,
                    limiter=_parse_limiter(),
                )
            else:
                self._json = loads(body)
        return self._json


class FastJSONRoute(APIRoute):
    # The token check of the router's routes, run before the body is read (None: none).
    before_body: ClassVar[BeforeBody | None] = None

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()
        check = type(self).before_body
        model: type[BaseModel] | None = None
        if self.body_field is not None and len(self.dependant.body_params) == 1:
            annotation = self.dependant.body_params[0].field_info.annotation
            if isinstance(annotation, type) and issubclass(annotation, BaseModel):
                model = annotation

        async def parse_with_orjson(request: Request) -> Response:
            if check is not None:
                request.state.principal = await check(request)
            fast = FastJSONRequest(request.scope, request.receive)
            fast.body_model = model
            return await handler(fast)

        return parse_with_orjson


def json_route(before_body: BeforeBody) -> type[FastJSONRoute]:
    """A :class:`FastJSONRoute` whose routes run ``before_body(request)`` (the token check,
    returning the principal) before reading the body."""
    return type("CheckedJSONRoute", (FastJSONRoute,), {"before_body": staticmethod(before_body)})
