"""A real `cdpr-sag serve` under a hostile client (issue 15, items 1, 2 and 8): the token is
checked before the body is read, sizes are refused early, large bodies are parsed off the event
loop, expensive solves run in the bounded compute pool (admitted by their estimated cost,
stopped at the deadline or when the client leaves), and slow clients are cut off.

`/healthz` must answer within 100 ms while the abusive requests run: measured here, in a
bounded loop, against the served process."""

from __future__ import annotations

import statistics
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import orjson
import pytest

from cdpr.costs import estimate_ik_seconds
from tests.e2e.harness import Stack
from tests.reliability.served import (
    closed_by_server,
    connect,
    head,
    many_cables,
    read_response,
    slow_poses,
)

MAX_BODY = 8 * 1024 * 1024
IK = "/api/v1/robots/paper/ik"
HEALTHZ_LIMIT = 0.1  # s


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    served = Stack(
        tmp_path_factory.mktemp("served"),
        env={
            "CDPR_MAX_BODY_BYTES": str(MAX_BODY),
            "CDPR_REQUEST_DEADLINE_SECONDS": "2",
            "CDPR_COMPUTE_BUDGET_SECONDS": "6",
            "CDPR_HEADER_TIMEOUT_SECONDS": "1",
            "CDPR_BODY_TIMEOUT_SECONDS": "1",
            "CDPR_MAX_CONNECTIONS": "64",
        },
    )
    served.start_api()
    try:
        yield served
    finally:
        served.stop()


@pytest.fixture(scope="module")
def sixteen(stack: Stack) -> str:
    """A 16-cable robot of the stack's team (its coupled statics take seconds per pose)."""
    return str(stack.call("POST", "/api/v1/robots", 201, json=many_cables(16)).json()["id"])


class HealthProbe:
    """`/healthz` latencies measured while something else runs (a bounded loop)."""

    def __init__(self, stack: Stack) -> None:
        self.client = httpx.Client(base_url=stack.base_url, timeout=10)
        self.latencies: list[float] = []

    def measure(
        self, count: int = 30, pause: float = 0.05, running: threading.Event | None = None
    ) -> list[float]:
        for _ in range(count):
            start = time.perf_counter()
            assert self.client.get("/healthz").status_code == 200
            self.latencies.append(time.perf_counter() - start)
            if running is not None and not running.is_set():
                break
            time.sleep(pause)
        self.client.close()
        return self.latencies


def in_threads(count: int, target: Any) -> tuple[list[threading.Thread], list[Any]]:
    """``count`` threads running ``target``; their results in the list, as they finish."""
    results: list[Any] = []

    def run() -> None:
        results.append(target())

    threads = [threading.Thread(target=run) for _ in range(count)]
    for thread in threads:
        thread.start()
    return threads, results


# Every API route that takes a body, not only `ik`: the token is authenticated first.
BODY_ROUTES = [
    IK,
    "/api/v1/robots/paper/fk",
    "/api/v1/robots/paper/trajectories/evaluate",
    "/api/v1/robots/paper/trajectories/batches",
    "/api/v1/robots",
    "/api/v1/robots/paper/datasets",
    "/api/v1/models/paper-sag/versions/import",
    "/api/v1/models",
    "/api/v1/keys",
]


@pytest.mark.parametrize("path", BODY_ROUTES)
@pytest.mark.parametrize("token", [None, "cdpr_not-a-token"])
def test_a_body_without_a_valid_token_is_401_before_it_is_read(
    stack: Stack, token: str | None, path: str
) -> None:
    with connect(stack) as sock:
        # 6 MB announced, 64 kB sent: the answer comes without the rest.
        sock.sendall(head(path, length=6_000_000, token=token) + b'{"poses": [' + b" " * 65536)
        status, data = read_response(sock)
    assert status == 401, data[:300]
    assert b"application/problem+json" in data


def test_a_declared_length_over_the_limit_is_413_before_it_is_read(stack: Stack) -> None:
    with connect(stack) as sock:
        sock.sendall(head(IK, length=MAX_BODY + 1, token=stack.token) + b'{"poses": [')
        status, data = read_response(sock)
    assert status == 413, data[:300]
    assert b"application/problem+json" in data


def test_a_body_without_a_length_is_cut_off_at_the_limit(stack: Stack) -> None:
    chunk = b" " * 65536
    framed = f"{len(chunk):x}\r\n".encode() + chunk + b"\r\n"
    sent = 0
    with connect(stack) as sock:
        sock.sendall(
            head(IK, token=stack.token, extra="Transfer-Encoding: chunked\r\n") + b"1\r\n{\r\n"
        )
        sock.settimeout(10)
        try:
            while sent < 4 * MAX_BODY:  # bounded: the server must answer well before
                sock.sendall(framed)
                sent += len(chunk)
        except (BrokenPipeError, ConnectionResetError):
            pass
        status, data = read_response(sock)
    assert status == 413, data[:300]
    assert sent <= 2 * MAX_BODY, f"the server read {sent} bytes past a limit of {MAX_BODY}"


def _big_body(n: int) -> bytes:
    rng = np.random.default_rng(3)
    poses = np.round(
        np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(0.5, 2.5, n)]), 4
    ).tolist()
    return orjson.dumps({"poses": poses, "fields": ["cable_length"]})


def _post_raw(stack: Stack, body: bytes, token: str | None) -> int:
    """POST the body over a raw socket and read the whole answer (sendall and recv leave the
    GIL to the other threads of this process, unlike a client that parses the answer)."""
    data = b""
    with connect(stack, timeout=60) as sock:
        try:
            sock.sendall(
                head(IK, length=len(body), token=token, extra="Connection: close\r\n") + body
            )
            while chunk := sock.recv(1 << 20):
                data += chunk
        except (BrokenPipeError, ConnectionResetError):
            # Refused before the body was read: the server answered and closed while this
            # client was still sending (the kernel then drops the answer with a reset).
            pass
    return int(data.split(b" ", 2)[1]) if data.startswith(b"HTTP/1.1 ") else 0


def test_healthz_stays_fast_while_large_bodies_are_parsed_and_solved(stack: Stack) -> None:
    body = _big_body(100_000)  # about 2.4 MB; three at once, and three without a token
    assert len(body) < MAX_BODY
    idle = HealthProbe(stack).measure(count=20)  # the baseline, in the same run
    probe = HealthProbe(stack)
    threads, results = in_threads(3, lambda: _post_raw(stack, body, stack.token))
    others, refused = in_threads(3, lambda: _post_raw(stack, body, None))
    latencies = probe.measure(count=40)
    for thread in threads + others:
        thread.join(60)
    assert sorted(results) == [200, 200, 200]
    assert set(refused) <= {401, 0}, refused  # 0: reset while sending, refused unread
    ninetieth = statistics.quantiles(latencies, n=10)[-1]
    print(
        f"/healthz during 3 x {len(body) / 1e6:.1f} MB IK bodies (+3 without a token): "
        f"median {statistics.median(latencies) * 1e3:.1f} ms, 90th percentile "
        f"{ninetieth * 1e3:.1f} ms, max {max(latencies) * 1e3:.1f} ms; idle: median "
        f"{statistics.median(idle) * 1e3:.1f} ms, max {max(idle) * 1e3:.1f} ms"
    )
    # Before issue 15 the loop stalled for the whole parse of every body (seconds). The 90th
    # percentile, not the maximum: on a loaded machine the OS alone delays a process by tens
    # of ms now and then (see the idle maximum printed above).
    assert ninetieth < HEALTHZ_LIMIT, latencies
    assert max(latencies) < 3 * HEALTHZ_LIMIT, latencies


def test_coupled_statics_of_many_cables_run_off_the_loop_and_stop_at_the_deadline(
    stack: Stack, sixteen: str
) -> None:
    outcome: dict[str, Any] = {}
    running = threading.Event()
    running.set()

    def post() -> None:
        start = time.perf_counter()
        response = stack.client.post(
            f"/api/v1/robots/{sixteen}/ik", json={"poses": slow_poses(20), "statics": "coupled"}
        )
        outcome.update(
            status=response.status_code, body=response.json(), seconds=time.perf_counter() - start
        )
        running.clear()

    thread = threading.Thread(target=post)
    thread.start()
    time.sleep(0.2)
    latencies = HealthProbe(stack).measure(count=60, running=running)
    thread.join(30)
    assert outcome["status"] == 504, outcome
    assert outcome["body"]["type"] == "/problems/deadline-exceeded"
    assert outcome["seconds"] < 2 + 1.5  # the deadline (2 s) and a checkpoint's time
    print(
        f"16 cables, coupled, 20 poses: 504 after {outcome['seconds']:.2f} s; /healthz max "
        f"{max(latencies) * 1e3:.1f} ms"
    )
    assert max(latencies) < HEALTHZ_LIMIT, latencies


def test_the_compute_pool_admits_by_estimated_cost_and_frees_abandoned_work(
    stack: Stack, sixteen: str
) -> None:
    # About 0.57 s estimated per pose (16 cables, coupled): 8 poses, 4.5 s, are admitted into
    # an idle pool; a second such request would exceed the budget of 6 s.
    poses = slow_poses(8, seed=7)
    assert 6 / 2 < estimate_ik_seconds(len(poses), 16, "catenary", "coupled") < 6
    body = orjson.dumps({"poses": poses, "statics": "coupled"})
    headers = {"Authorization": f"Bearer {stack.token}", "Content-Type": "application/json"}
    path = f"/api/v1/robots/{sixteen}/ik"
    first = connect(stack)
    first.sendall(head(path, length=len(body), token=stack.token) + body)
    time.sleep(0.3)
    second = stack.client.post(path, content=body, headers=headers)
    assert second.status_code == 503, second.text
    assert int(second.headers["Retry-After"]) >= 1
    assert second.json()["type"] == "/problems/unavailable"
    # The first client goes away: its work stops, and the pool admits again within a moment.
    first.close()
    admitted_after = None
    start = time.monotonic()
    while time.monotonic() - start < 3:
        small = stack.client.post(path, json={"poses": slow_poses(1, seed=9), "statics": "coupled"})
        if small.status_code != 503:
            admitted_after = time.monotonic() - start
            break
        time.sleep(0.1)
    assert admitted_after is not None, "an abandoned request still holds the compute pool"
    print(f"pool free again {admitted_after:.2f} s after the client left")
    # The cheap requests never queue behind the pool: a robot listing answers meanwhile.
    assert stack.client.get("/api/v1/robots").status_code == 200


def test_a_coupled_workspace_of_many_cables_stops_at_the_deadline(stack: Stack) -> None:
    body = {**many_cables(16, seed=3), "workspace_box": {"min": [-2, -2, 0.5], "max": [2, 2, 3]}}
    robot = stack.call("POST", "/api/v1/robots", 201, json=body).json()["id"]
    start = time.perf_counter()
    response = stack.client.get(
        f"/api/v1/robots/{robot}/workspace",
        params={"nx": 5, "ny": 5, "nz": 5, "cable_model": "catenary", "statics": "coupled"},
    )
    seconds = time.perf_counter() - start
    assert response.status_code == 504, response.text
    assert response.json()["type"] == "/problems/deadline-exceeded"
    assert seconds < 2 + 1.5
    print(f"5 x 5 x 5 coupled workspace, 16 cables: 504 after {seconds:.2f} s")


def test_trickling_connections_are_closed_within_the_header_timeout(stack: Stack) -> None:
    sockets = [connect(stack) for _ in range(40)]
    start = time.monotonic()
    for sock in sockets:
        sock.sendall(b"POST /api/v1/robots/paper/ik HTTP/1.1\r\nHost: x\r\n")
    # Trickle a header byte every 0.2 s: the head never completes.
    closed = [False] * len(sockets)
    while time.monotonic() - start < 4 and not all(closed):
        for index, sock in enumerate(sockets):
            if closed[index]:
                continue
            try:
                sock.sendall(b"X")
            except (BrokenPipeError, ConnectionResetError):
                closed[index] = True
                continue
            closed[index] = closed_by_server(sock, 0.005)
        time.sleep(0.2)
    elapsed = time.monotonic() - start
    for sock in sockets:
        sock.close()
    assert all(closed), f"{closed.count(False)} of {len(sockets)} trickling connections open"
    assert elapsed < 1 + 2  # CDPR_HEADER_TIMEOUT_SECONDS = 1, and the loop's steps
    print(f"{len(sockets)} trickling connections closed within {elapsed:.2f} s")


def test_a_stalled_body_is_408_and_closed(stack: Stack) -> None:
    with connect(stack) as sock:
        sock.sendall(head(IK, length=1000, token=stack.token) + b'{"poses": [[0, 0, 1]')
        start = time.monotonic()
        status, data = read_response(sock)
        assert status == 408, data[:300]
        assert closed_by_server(sock, 2)
    assert time.monotonic() - start < 1 + 1.5


def test_connections_beyond_the_cap_are_closed_at_once(stack: Stack) -> None:
    sockets = [connect(stack) for _ in range(64 + 16)]
    time.sleep(0.3)
    closed = sum(closed_by_server(sock, 0.01) for sock in sockets)
    for sock in sockets:
        sock.close()
    # All but the cap (64) are closed at once, well before the 1 s header timeout.
    assert closed >= 16, closed


def test_the_served_process_answers_normally_afterwards(stack: Stack, tmp_path: Path) -> None:
    response = stack.call("POST", IK, json={"poses": [[0, 0, 1]]})
    assert response.json()["status"] == ["ok"]
