"""Request body limits: size (413 problem+json, from Content-Length before the body is read, or
while it streams) and stalls (408 when no byte arrives for ``body_timeout`` seconds); and the
``X-Content-Type-Options: nosniff`` of every answer (:class:`NoSniffMiddleware`)."""

from __future__ import annotations

import anyio
from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.kit.errors import PayloadTooLarge, problem_response

# The rest of a refused body is never read: the connection is closed after the answer.
CLOSE = {"Connection": "close"}


class BodyLimitMiddleware:
    def __init__(self, app: ASGIApp, max_body_bytes: int, body_timeout: float = 30.0) -> None:
        self.app = app
        self.max_body_bytes = max_body_bytes
        self.body_timeout = body_timeout

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.max_body_bytes
        detail = f"the request body exceeds the limit of {limit} bytes (CDPR_MAX_BODY_BYTES)"
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = -1
                if declared > limit:
                    response = problem_response(
                        status=413,
                        title=PayloadTooLarge.title,
                        detail=detail,
                        slug=PayloadTooLarge.slug,
                        instance=scope.get("path"),
                        headers=CLOSE,
                    )
                    await response(scope, receive, send)
                    return
                break
        received = 0
        complete = scope.get("method") in ("GET", "HEAD", "OPTIONS", "DELETE")
        timeout = self.body_timeout

        async def counting_receive() -> Message:
            nonlocal received, complete
            if complete:  # after the body: the next message is the disconnect, no timeout
                return await receive()
            with anyio.move_on_after(timeout) as waited:
                message = await receive()
            if waited.cancelled_caught:
                raise HTTPException(
                    408,
                    f"the request body stalled: no byte for {timeout:g} s "
                    "(CDPR_BODY_TIMEOUT_SECONDS)",
                    headers=CLOSE,
                )
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    # An HTTPException raised while FastAPI reads the body reaches the handlers.
                    raise HTTPException(413, detail, headers=CLOSE)
                complete = not message.get("more_body", False)
            else:
                complete = True
            return message

        await self.app(scope, counting_receive, send)


NOSNIFF = (b"x-content-type-options", b"nosniff")


class NoSniffMiddleware:
    """``X-Content-Type-Options: nosniff`` on every answer (once: not added where the answer
    has it already): a browser never takes a JSON (or CSV, or problem+json) answer for another
    type."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def send_with_header(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", ()))
                # A route that sets it itself (the dashboard's assets) keeps its one header.
                if not any(name.lower() == NOSNIFF[0] for name, _ in headers):
                    headers.append(NOSNIFF)
                message["headers"] = headers
            await send(message)

        await self.app(scope, receive, send_with_header)
