"""``WS /api/v1/robots/{robot_id}/stream``: inverse kinematics over one connection, for
control loops.

Each message is an ``ik`` body and gets, in order, exactly the answer ``POST …/ik`` would
give (messages are solved as they arrive, several at once when the client sends faster than
one is answered, and answered in the order they came): the message is parsed by the route's
JSON reader and validated against the same :class:`IKRequest`, solved by the same
:func:`service.kinematics.ik.service.answer` (limits, surrogate, micro-batching, compute pool),
and any error becomes the route's problem document (:func:`service.kit.errors.problem_handler`),
sent as a message; the stream goes on.

The token (``Authorization: Bearer …``, scope ``read``) and the robot are checked before the
handshake is accepted: a refusal is the route's 401/403/404 problem+json as the handshake's
HTTP answer (servers without the denial-response extension: close code 1008). They are looked
up again for each message (from the principal and robot caches), so a
message sees a new revision of a robot named by name as the route does, and a revoked token
ends the stream (1008) once the process's principal cache lets it go. A stream silent for
``CDPR_STREAM_IDLE_SECONDS`` is closed (1000, ``idle``); the server closes every stream on
shutdown (1012, uvicorn).
"""

from __future__ import annotations

import asyncio
from typing import Any

import anyio.to_thread
from fastapi import APIRouter, WebSocket
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError
from starlette.requests import Request
from starlette.websockets import WebSocketDisconnect

from service.kinematics.deps import KinematicsCall, kinematics_call
from service.kinematics.ik.schemas import IKRequest
from service.kinematics.ik.service import answer
from service.kit.compute import compute_of
from service.kit.errors import (
    InvalidInput,
    MalformedJSON,
    PayloadTooLarge,
    ServiceError,
    Unauthenticated,
    problem_handler,
)
from service.kit.routing import OFF_LOOP_BYTES, loads
from service.robots.schemas import RobotRef

router = APIRouter(prefix="/api/v1/robots", tags=["kinematics"])

POLICY_VIOLATION = 1008
NORMAL = 1000
MAX_IN_FLIGHT = 256  # messages of one stream being solved or answered at once


def _as_request(websocket: WebSocket) -> Request:
    """The handshake as an HTTP request, for the dependencies the ``ik`` route uses (they
    read its headers and its app only)."""
    return Request({**websocket.scope, "type": "http", "method": "GET"}, websocket.receive)


def _parse(raw: bytes) -> IKRequest:
    """A message as the route reads a body: UTF-8 JSON (NaN and Infinity become the 422 of
    their field), an object validated against :class:`IKRequest`."""
    try:
        data = loads(raw)
    except ValueError as error:  # json.JSONDecodeError
        position = getattr(error, "pos", None)
        raise MalformedJSON(
            "the message is not valid JSON",
            errors=[
                {
                    "loc": ["body"],
                    "field": "body",
                    "message": f"invalid JSON at position {position}: {error}",
                    "type": "json_invalid",
                }
            ],
        ) from None
    if not isinstance(data, dict):
        raise InvalidInput.at(
            ("body",), "a message is an `ik` body: a JSON object with `poses`", error_type="type"
        )
    try:
        return IKRequest.model_validate(data)
    except ValidationError as error:
        raise RequestValidationError(
            [
                {**entry, "loc": ("body", *entry["loc"])}
                for entry in error.errors(include_url=False, include_context=False)
            ]
        ) from None


async def _refuse(websocket: WebSocket, request: Request, error: Exception) -> None:
    """Refuse the handshake with the route's problem (or close 1008 where the server cannot
    answer a handshake with a response)."""
    response = await problem_handler(request, error)
    if "websocket.http.response" in websocket.scope.get("extensions", {}):
        await websocket.send_denial_response(response)
    else:
        await websocket.close(POLICY_VIOLATION, reason=str(getattr(error, "detail", ""))[:120])


async def _one(raw: bytes, request: Request, robot_id: str) -> bytes:
    """The answer of one message, as ``POST …/ik`` would give it (an error raises)."""
    call: KinematicsCall = await kinematics_call(request, robot_id)
    if len(raw) > call.services.settings.max_body_bytes:
        raise PayloadTooLarge(
            f"the message is {len(raw)} bytes; the limit is "
            f"{call.services.settings.max_body_bytes} (CDPR_MAX_BODY_BYTES)"
        )
    if len(raw) > OFF_LOOP_BYTES:  # as the route: a large body is parsed off the event loop
        body = await anyio.to_thread.run_sync(_parse, raw)
    else:
        body = _parse(raw)
    return await answer(body, call, compute_of(request), None)


async def _problem(request: Request, error: Exception) -> tuple[str, bool]:
    """The problem document of ``error`` and whether the stream must end (its token is no
    longer accepted)."""
    problem = await problem_handler(request, error)
    refused = isinstance(error, Unauthenticated) or (
        isinstance(error, ServiceError) and error.status == 403
    )
    return bytes(problem.body).decode(), refused


class _Stream:
    """One accepted stream: messages are solved as they arrive, each in a task of its own (so
    that those waiting together share one core call, service.kinematics.batching), and
    answered in arrival order by the writer; at most ``MAX_IN_FLIGHT`` at once (the reader
    then waits)."""

    def __init__(self, websocket: WebSocket, request: Request, robot_id: str) -> None:
        self.websocket, self.request, self.robot_id = websocket, request, robot_id
        self.answers: asyncio.Queue[asyncio.Task[bytes] | None] = asyncio.Queue(MAX_IN_FLIGHT)
        self.writer_waits = True  # the writer has answered everything it was given

    async def run(self, idle: float) -> None:
        writer = asyncio.create_task(self.write())
        try:
            closing = await self.read(writer, idle)
            if closing is not None:  # idle: answer what was asked, then close
                await self.answers.put(None)
                if await writer:
                    await self.websocket.close(NORMAL, reason=closing)
        finally:  # the client went away, or the stream is over: nothing more to answer
            writer.cancel()
            while not self.answers.empty():
                task = self.answers.get_nowait()
                if task is not None:
                    task.cancel()

    async def read(self, writer: asyncio.Task[bool], idle: float) -> str | None:
        """Receive until the client goes away or the writer ends (None), or until nothing has
        come nor is being answered for ``idle`` seconds (the close reason)."""
        while not writer.done():
            try:
                async with asyncio.timeout(idle):
                    message = await self.websocket.receive()
            except TimeoutError:
                if self.answers.empty() and self.writer_waits:
                    return "idle"
                continue
            if message["type"] == "websocket.disconnect":
                return None
            text: str | None = message.get("text")
            raw: Any = text.encode() if text is not None else (message.get("bytes") or b"")
            await self.answers.put(asyncio.create_task(_one(raw, self.request, self.robot_id)))
        return None

    async def write(self) -> bool:
        """Send each answer in order; False once the stream is over (the client went away,
        or its token was refused: closed 1008), True when told to stop (None)."""
        while True:
            self.writer_waits = True
            solving = await self.answers.get()
            self.writer_waits = False
            if solving is None:
                return True
            refused = False
            try:
                text = (await solving).decode()
            except Exception as error:
                text, refused = await _problem(self.request, error)
            try:
                await self.websocket.send_text(text)
                if refused:
                    await self.websocket.close(POLICY_VIOLATION, reason="token refused")
                    return False
            except (WebSocketDisconnect, RuntimeError):  # the client went away meanwhile
                return False


@router.websocket("/{robot_id}/stream", name="ik_stream")
async def ik_stream(websocket: WebSocket, robot_id: RobotRef) -> None:
    """Each message an `ik` body, each answer the `ik` answer (or a problem document), in
    order. See docs/api.md, Streaming."""
    request = _as_request(websocket)
    try:
        first = await kinematics_call(request, robot_id)
    except Exception as error:
        await _refuse(websocket, request, error)
        return
    await websocket.accept()
    await _Stream(websocket, request, robot_id).run(first.services.settings.stream_idle_seconds)
