"""Helpers of the reliability tests that need a real server: raw sockets (partial requests,
trickling clients) and a robot with many cables."""

from __future__ import annotations

import socket
import time
from typing import Any

import numpy as np

from tests.e2e.harness import Stack


def many_cables(m: int, seed: int = 1) -> dict[str, Any]:
    """A robot body with ``m`` anchors at random over an 8 x 8 m square, 3.5 to 4.5 m high
    (the coupled statics of its poses are slow: seconds to minutes before issue 15's bounds)."""
    rng = np.random.default_rng(seed)
    anchors = np.column_stack(
        [rng.uniform(-4, 4, m), rng.uniform(-4, 4, m), rng.uniform(3.5, 4.5, m)]
    )
    return {
        "name": f"cables-{m}-{seed}",
        "anchors": np.round(anchors, 3).tolist(),
        "cable": {"linear_density": 0.24, "axial_stiffness": None, "diameter": 0.008},
        "tension_limits": [80, 3000],
        "end_effector_mass": 100,
    }


def slow_poses(n: int, seed: int = 1) -> list[list[float]]:
    rng = np.random.default_rng(seed + 1000)
    return np.round(
        np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(0.5, 3, n)]), 3
    ).tolist()


def connect(stack: Stack, timeout: float = 10.0) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", stack.port), timeout=timeout)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return sock


def head(
    path: str, *, length: int | None = None, token: str | None = None, extra: str = ""
) -> bytes:
    lines = [f"POST {path} HTTP/1.1", "Host: 127.0.0.1", "Content-Type: application/json"]
    if length is not None:
        lines.append(f"Content-Length: {length}")
    if token is not None:
        lines.append(f"Authorization: Bearer {token}")
    return ("\r\n".join(lines) + "\r\n" + extra + "\r\n").encode()


def read_response(sock: socket.socket) -> tuple[int, bytes]:
    """(status, whole bytes read) of the response's head (0 if the server closed first)."""
    data = b""
    while b"\r\n\r\n" not in data:
        try:
            chunk = sock.recv(65536)
        except ConnectionResetError:
            break
        if not chunk:
            break
        data += chunk
    if not data.startswith(b"HTTP/1.1 "):
        return 0, data
    return int(data.split(b" ", 2)[1]), data


def closed_by_server(sock: socket.socket, within: float) -> bool:
    """True if the server closes the connection (EOF or reset) within ``within`` seconds."""
    end = time.monotonic() + within
    while time.monotonic() < end:
        sock.settimeout(max(0.01, end - time.monotonic()))
        try:
            if sock.recv(65536) == b"":
                return True
        except (ConnectionResetError, BrokenPipeError):
            return True
        except TimeoutError:
            return False
    return False
