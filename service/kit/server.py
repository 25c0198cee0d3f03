"""Run the API in one or several processes.

With several processes each binds its own listening socket with ``SO_REUSEPORT``, so the kernel
spreads new connections over them by hash. (uvicorn's own ``--workers`` shares one socket, and
the first process to wake accepts every pending connection: a burst of keep-alive clients then
lands mostly on one process while the others idle.)
"""

from __future__ import annotations

import asyncio
import faulthandler
import logging
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from types import FrameType
from typing import Any

APP = "service.app:create_app"
MAX_RESTARTS = 10
GRACEFUL_SHUTDOWN_SECONDS = 10
# A signal to stop ends the process within this long whatever its threads do (a thread stuck
# in a solver call would keep it alive for good: the interpreter joins its threads at exit):
# past it the threads' stacks are logged and the process exits at once, with code 1.
EXIT_WITHIN_SECONDS = 30.0

logger = logging.getLogger("cdpr.server")


# Paths a connection beyond the cap may still ask for: the probes of an orchestrator.
HEALTH_PATHS = frozenset({"/healthz", "/readyz"})
# Connections beyond CDPR_MAX_CONNECTIONS kept open for health probes only.
RESERVED_CONNECTIONS = 16


class _Guarded:
    """Slow-client limits of an HTTP protocol of uvicorn (a mixin of its h11 and httptools
    protocols): a connection that has not sent a whole request head within ``header_timeout``
    of connecting (or of its previous response) is closed. uvicorn has neither: its keep-alive
    timer starts only after a first response, and ``limit_concurrency`` answers 503 to a request
    but never closes a connection that sends none (connections that trickle bytes stay open).

    At the cap of ``max_connections`` open at once, a new connection first closes the
    connection that has been idle longest (waiting for a request head: never sent one, sent
    part of one, or between keep-alive requests), so that idle connections never lock out a
    client with a request to send, nor the health probes. When none is idle (every connection
    has a request in flight), the new one is kept, up to :data:`RESERVED_CONNECTIONS` more, for
    the health probes only (:data:`HEALTH_PATHS`; any other request there is 503 and closed);
    beyond, it is closed."""

    header_timeout: float = 10.0
    max_connections: int = 1000
    connections: set[Any]
    cycle: Any
    app: Any
    loop: asyncio.AbstractEventLoop
    transport: asyncio.Transport
    _head_timer: asyncio.TimerHandle | None = None
    _waiting_since: Any = None  # the cycle before the awaited head (a new head replaces it)
    _idle_since: float = 0.0  # when it began waiting for a head

    def connection_made(self, transport: asyncio.Transport) -> None:
        super().connection_made(transport)  # type: ignore[misc]
        if len(self.connections) > self.max_connections and not self._close_idlest():
            if len(self.connections) > self.max_connections + RESERVED_CONNECTIONS:
                transport.close()
                return
            self.app = _health_only(self.app)
        self._await_head()

    def _idle(self) -> bool:
        return self.cycle is self._waiting_since and not self.transport.is_closing()

    def _close_idlest(self) -> bool:
        """Close the connection idle longest (not this one); False if none is idle."""
        idlest: _Guarded | None = None
        for connection in self.connections:
            if (
                connection is not self
                and isinstance(connection, _Guarded)
                and connection._head_timer is not None
                and connection._idle()
                and (idlest is None or connection._idle_since < idlest._idle_since)
            ):
                idlest = connection
        if idlest is None:
            return False
        idlest.transport.close()
        return True

    def _await_head(self) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
        self._waiting_since = waiting_since = self.cycle  # a new request head replaces the cycle
        self._idle_since = time.monotonic()
        self._head_timer = self.loop.call_later(
            self.header_timeout, self._head_timed_out, waiting_since
        )

    def _head_timed_out(self, waiting_since: Any) -> None:
        self._head_timer = None
        if self.cycle is waiting_since and not self.transport.is_closing():
            self.transport.close()

    def handle_websocket_upgrade(self, *args: Any) -> None:
        # The connection becomes the WebSocket protocol's (IK stream): no head is awaited any
        # more, and the timer must not close the transport under it.
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None
        super().handle_websocket_upgrade(*args)  # type: ignore[misc]

    def on_response_complete(self) -> None:
        super().on_response_complete()  # type: ignore[misc]
        if not self.transport.is_closing():
            self._await_head()

    def connection_lost(self, exc: Exception | None) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None
        super().connection_lost(exc)  # type: ignore[misc]


def _health_only(app: Any) -> Any:
    """``app`` for the health probes only: any other request is 503 problem+json, closed."""

    async def health_only(scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http" or scope.get("path") in HEALTH_PATHS:
            await app(scope, receive, send)
            return
        from service.kit.errors import Unavailable, problem_response

        response = problem_response(
            status=503,
            title=Unavailable.title,
            detail="the server is at its connection limit (CDPR_MAX_CONNECTIONS); this "
            "connection serves the health probes only",
            slug=Unavailable.slug,
            instance=scope.get("path"),
            headers={"Connection": "close", "Retry-After": "1"},
        )
        await response(scope, receive, send)

    return health_only


def guarded_protocol(header_timeout: float, max_connections: int) -> type[asyncio.Protocol]:
    """uvicorn's HTTP protocol (httptools where installed, else h11) with :class:`_Guarded`."""
    base: type[asyncio.Protocol]
    try:
        from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol as base
    except ImportError:
        from uvicorn.protocols.http.h11_impl import H11Protocol as base
    attrs = {"header_timeout": header_timeout, "max_connections": max_connections}
    return type(f"Guarded{base.__name__}", (_Guarded, base), attrs)


def _config(**options: Any) -> Any:
    """uvicorn's Config with the service's slow-client limits (CDPR_HEADER_TIMEOUT_SECONDS,
    CDPR_MAX_CONNECTIONS, CDPR_KEEP_ALIVE_SECONDS; the body timeout is BodyLimitMiddleware's)."""
    import uvicorn

    from service.kit.settings import Settings

    settings = Settings()
    return uvicorn.Config(
        APP,
        factory=True,
        timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_SECONDS,
        http=guarded_protocol(settings.header_timeout_seconds, settings.max_connections),
        limit_concurrency=settings.max_connections + RESERVED_CONNECTIONS + 16,
        timeout_keep_alive=settings.keep_alive_seconds,
        **options,
    )


def _server(config: Any) -> Any:
    """A uvicorn Server whose SIGINT/SIGTERM also stops the running computations (they stop at
    their next checkpoint, answered 503), so that shutting down never waits for a solve."""
    import uvicorn

    class Server(uvicorn.Server):
        def handle_exit(self, sig: int, frame: FrameType | None) -> None:
            from service.kit.compute import cancel_all

            cancel_all("the server is shutting down")
            arm_exit_watchdog()
            super().handle_exit(sig, frame)

    return Server(config)


_watchdog: threading.Timer | None = None


def _force_exit(reason: str) -> None:
    names = [t.name for t in threading.enumerate() if t is not threading.current_thread()]
    message = f"cdpr-sag: {reason}; exiting now (threads still running: {names})"
    logger.error(message)
    print(message, file=sys.stderr, flush=True)
    faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
    sys.stderr.flush()
    os._exit(1)


def arm_exit_watchdog(seconds: float = EXIT_WITHIN_SECONDS) -> None:
    """End the process ``seconds`` from now if it is still running (once per process)."""
    global _watchdog
    if _watchdog is not None:
        return
    _watchdog = threading.Timer(
        seconds, _force_exit, args=(f"still running {seconds:g} s after the signal to stop",)
    )
    _watchdog.daemon = True
    _watchdog.start()


def exit_if_threads_remain(grace: float = 1.0) -> None:
    """Called once the server has stopped: if compute threads are still stuck after ``grace``
    seconds (a computation in a solver call that never returns, answered and abandoned by the
    compute pool), log the threads and exit at once rather than wait for them forever (the
    interpreter joins its threads at exit)."""
    from service.kit.compute import stuck_threads

    end = time.monotonic() + grace
    while stuck_threads() and time.monotonic() < end:
        time.sleep(0.05)
    if stuck := stuck_threads():
        _force_exit(f"{stuck} compute threads did not stop with the server")


def _listening_socket(host: str, port: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    sock.bind((host, port))
    sock.listen(2048)
    return sock


def _serve_one(host: str, port: int, log_level: str, access_log: bool) -> None:
    config = _config(host=host, port=port, log_level=log_level, access_log=access_log)
    _server(config).run(sockets=[_listening_socket(host, port)])
    exit_if_threads_remain()


def run(*, host: str, port: int, processes: int, log_level: str, access_log: bool) -> None:
    """Serve until SIGINT/SIGTERM; a process that dies is replaced."""
    if processes == 1:
        one = _server(_config(host=host, port=port, log_level=log_level, access_log=access_log))
        try:
            one.run()
        except KeyboardInterrupt:  # the SIGINT uvicorn re-raises once it has shut down
            pass
        if not one.started:
            raise SystemExit(3)  # as uvicorn.run: the port is taken, the app failed to load
        return
    if port == 0 or not hasattr(socket, "SO_REUSEPORT"):
        import uvicorn

        uvicorn.run(
            APP,
            factory=True,
            host=host,
            port=port,
            workers=processes,
            log_level=log_level,
            access_log=access_log,
            timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_SECONDS,
        )
        return
    context = multiprocessing.get_context("spawn")
    stop = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}

    def start() -> multiprocessing.process.BaseProcess:
        process = context.Process(
            target=_serve_one, args=(host, port, log_level, access_log), name="cdpr-api"
        )
        process.start()
        return process

    children = [start() for _ in range(processes)]
    restarts = 0
    try:
        while not stop.wait(0.5):
            for index, child in enumerate(children):
                if not child.is_alive() and not stop.is_set():
                    restarts += 1
                    if restarts > MAX_RESTARTS:  # e.g. the port is taken: give up
                        raise SystemExit(
                            f"API processes keep exiting (last code {child.exitcode}); stopping"
                        )
                    children[index] = start()
    finally:
        for child in children:
            if child.is_alive() and child.pid is not None:
                child.terminate()  # SIGTERM: uvicorn shuts down gracefully
        for child in children:
            child.join(15)
            if child.is_alive():
                child.kill()
                child.join()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
