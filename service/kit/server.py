"""Run the API in one or several processes.

With several processes each binds its own listening socket with ``SO_REUSEPORT``, so the kernel
spreads new connections over them by hash. (uvicorn's own ``--workers`` shares one socket, and
the first process to wake accepts every pending connection: a burst of keep-alive clients then
lands mostly on one process while the others idle.)
"""

from __future__ import annotations

import multiprocessing
import signal
import socket
import threading
from types import FrameType

APP = "service.app:create_app"
MAX_RESTARTS = 10


def _listening_socket(host: str, port: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    sock.bind((host, port))
    sock.listen(2048)
    return sock


def _serve_one(host: str, port: int, log_level: str, access_log: bool) -> None:
    import uvicorn

    config = uvicorn.Config(APP, factory=True, host=host, port=port, log_level=log_level,
                            access_log=access_log, timeout_graceful_shutdown=10)
    uvicorn.Server(config).run(sockets=[_listening_socket(host, port)])


def run(*, host: str, port: int, processes: int, log_level: str, access_log: bool) -> None:
    """Serve until SIGINT/SIGTERM; a process that dies is replaced."""
    if processes == 1 or port == 0 or not hasattr(socket, "SO_REUSEPORT"):
        import uvicorn

        uvicorn.run(APP, factory=True, host=host, port=port, workers=processes,
                    log_level=log_level, access_log=access_log, timeout_graceful_shutdown=10)
        return
    context = multiprocessing.get_context("spawn")
    stop = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}

    def start() -> multiprocessing.process.BaseProcess:
        process = context.Process(target=_serve_one, args=(host, port, log_level, access_log),
                                  name="cdpr-api")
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
                        raise SystemExit(f"API processes keep exiting (last code "
                                         f"{child.exitcode}); stopping")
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
