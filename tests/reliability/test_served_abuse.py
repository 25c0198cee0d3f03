"""A real `cdpr-sag serve` under the abuses of issue 23 (items 3, 4 and 9): connection floods at
the cap, trajectory evaluations and their plots in the compute pool, a compute thread stuck for
good at SIGTERM, and `kill -9` of serve with its worker.

`/healthz` must answer within 100 ms during each abuse (measured here against the served
process), and no request may run past its deadline + 1 s."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.e2e.harness import Stack
from tests.reliability.served import connect, head, many_cables, read_response, slow_poses

HEALTHZ_LIMIT = 0.1  # s
DEADLINE = 2.0  # s, CDPR_REQUEST_DEADLINE_SECONDS of the served process
CAP = 1000  # CDPR_MAX_CONNECTIONS


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    served = Stack(
        tmp_path_factory.mktemp("abuse"),
        env={
            "CDPR_REQUEST_DEADLINE_SECONDS": str(DEADLINE),
            "CDPR_COMPUTE_BUDGET_SECONDS": "30",
            "CDPR_MAX_CONNECTIONS": str(CAP),
            "CDPR_BODY_TIMEOUT_SECONDS": "20",
        },
    )
    served.start_api()
    try:
        yield served
    finally:
        served.stop()


@pytest.fixture(scope="module")
def sixteen(stack: Stack) -> str:
    return str(stack.call("POST", "/api/v1/robots", 201, json=many_cables(16)).json()["id"])


def _probe(stack: Stack, path: str = "/healthz") -> tuple[int, float]:
    """(status, seconds) of one GET on a new connection (0: refused or closed)."""
    start = time.monotonic()
    try:
        with socket.create_connection(("127.0.0.1", stack.port), timeout=5) as sock:
            sock.sendall(f"GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n".encode())
            status, _ = read_response(sock)
    except OSError:
        status = 0
    return status, time.monotonic() - start


def _probes(stack: Stack, n: int = 20) -> list[tuple[int, float]]:
    results = []
    for _ in range(n):
        results.append(_probe(stack))
        time.sleep(0.02)
    return results


class HealthWatch:
    """`/healthz` latencies on a keep-alive connection while something else runs."""

    def __init__(self, stack: Stack) -> None:
        self.client = httpx.Client(base_url=stack.base_url, timeout=10)
        self.latencies: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run)

    def _run(self) -> None:
        while not self._stop.is_set():
            start = time.monotonic()
            assert self.client.get("/healthz").status_code == 200
            self.latencies.append(time.monotonic() - start)
            time.sleep(0.02)

    def __enter__(self) -> HealthWatch:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join(10)
        self.client.close()

    @property
    def max(self) -> float:
        return max(self.latencies)


def test_a_thousand_idle_connections_do_not_lock_out_healthz(stack: Stack) -> None:
    idle = [connect(stack) for _ in range(CAP)]
    try:
        time.sleep(0.3)
        results = _probes(stack)
        answer = stack.client.get("/api/v1/robots")  # a client with a request to send
    finally:
        for sock in idle:
            sock.close()
    statuses = [status for status, _ in results]
    slowest = max(seconds for _, seconds in results)
    print(
        f"{CAP} idle connections: /healthz {statuses.count(200)}/20 answered, max {slowest:.3f} s"
    )
    assert statuses == [200] * 20
    assert slowest <= HEALTHZ_LIMIT
    assert answer.status_code == 200


def test_at_the_cap_of_busy_connections_health_probes_still_answer(stack: Stack) -> None:
    """Every connection with a request in flight (a body that stalls): nothing idle to close,
    so a reserved connection serves the probes; any other request there is 503."""
    busy = []
    try:
        for _ in range(CAP):
            sock = connect(stack)
            sock.sendall(
                head("/api/v1/robots/paper/ik", length=1000, token=stack.token) + b'{"poses": ['
            )
            busy.append(sock)
        time.sleep(3.0)
        results = _probes(stack)
        ready, _ = _probe(stack, "/readyz")
        other, _ = _probe(stack, "/api/v1/robots")
    finally:
        for sock in busy:
            sock.close()
    statuses = [status for status, _ in results]
    slowest = max(seconds for _, seconds in results)
    print(f"{CAP} busy connections: /healthz {statuses.count(200)}/20, max {slowest:.3f} s")
    print([round(s, 3) for _, s in results])
    assert statuses == [200] * 20
    assert slowest <= HEALTHZ_LIMIT
    assert ready == 200
    assert other == 503


def _trajectory(robot: str, nodes: int, **extra: Any) -> tuple[str, dict[str, Any]]:
    return (
        f"/api/v1/robots/{robot}/trajectories/evaluate",
        {"path": {"type": "nodes", "nodes": slow_poses(nodes)}, **extra},
    )


def test_a_coupled_trajectory_stops_at_the_deadline_off_the_loop(
    stack: Stack, sixteen: str
) -> None:
    url, body = _trajectory(sixteen, 30, statics="coupled")
    with HealthWatch(stack) as watch:
        start = time.monotonic()
        response = stack.client.post(url, json=body)
        seconds = time.monotonic() - start
    print(
        f"16-cable coupled trajectory: {response.status_code} after {seconds:.2f} s; "
        f"/healthz max {watch.max:.3f} s"
    )
    assert response.status_code == 504, response.text
    assert seconds < DEADLINE + 1.0
    assert watch.max <= HEALTHZ_LIMIT


def test_a_trajectory_whose_client_left_frees_the_pool(stack: Stack, sixteen: str) -> None:
    """Two coupled trajectories of about 17 s estimated each do not fit the budget (30 s) at
    once: the second is admitted only because the first stopped when its client left."""
    url, body = _trajectory(sixteen, 30, statics="coupled")
    payload = httpx.Request("POST", stack.base_url + url, json=body).read()
    sock = connect(stack)
    sock.sendall(head(url, length=len(payload), token=stack.token) + payload)
    time.sleep(0.3)
    sock.close()  # the client leaves
    time.sleep(0.4)
    start = time.monotonic()
    second = stack.client.post(url, json=body)
    print(f"after a client left: {second.status_code} in {time.monotonic() - start:.2f} s")
    assert second.status_code == 504, second.text  # admitted, then stopped by its deadline


def test_a_trajectory_plot_renders_off_the_event_loop(stack: Stack) -> None:
    url, body = _trajectory("paper", 6000, cable_model="straight")
    with HealthWatch(stack) as watch:
        start = time.monotonic()
        response = stack.client.post(url, params={"format": "png", "plot": "lengths"}, json=body)
        seconds = time.monotonic() - start
    print(
        f"PNG of 6,000 nodes: {response.status_code} in {seconds:.2f} s; "
        f"/healthz max {watch.max:.3f} s over {len(watch.latencies)} probes"
    )
    assert response.status_code in (200, 504), response.text[:300]
    assert response.status_code != 200 or response.content.startswith(b"\x89PNG")
    assert seconds < DEADLINE + 1.0
    assert watch.max <= HEALTHZ_LIMIT


def test_a_30_mb_body_of_too_many_values_is_413_at_once(stack: Stack) -> None:
    """Authenticated, under the body limit (32 MiB), 2 M poses: refused before it is parsed
    (it took 10.7 s and 1.7 GB before its 413 in the issue, `/healthz` max 614 ms)."""
    n = 30_000_000 // 16
    body = ('{"poses": [' + ",".join(["[0.12,0.34,1.5]"] * n) + "]}").encode()
    with HealthWatch(stack) as watch:
        start = time.monotonic()
        response = stack.client.post(
            "/api/v1/robots/paper/ik",
            content=body,
            headers={"Content-Type": "application/json"},
        )
        seconds = time.monotonic() - start
    print(
        f"{len(body) / 1e6:.0f} MB body: {response.status_code} in {seconds:.2f} s; "
        f"/healthz max {watch.max:.3f} s"
    )
    assert response.status_code == 413, response.text[:300]
    assert "CDPR_MAX_BODY_VALUES" in response.json()["detail"]
    assert seconds < 2.0
    assert watch.max <= HEALTHZ_LIMIT


# -- a compute thread stuck for good, SIGTERM, kill -9 -----------------------------------------
def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_gone(pid: int, within: float) -> bool:
    end = time.monotonic() + within
    while time.monotonic() < end:
        if not _alive(pid):
            return True
        time.sleep(0.1)
    return False


def _serve_stuck(stack: Stack) -> subprocess.Popen[bytes]:
    """serve (with its worker) whose HiGHS calls never return (tests/reliability/stuck_serve.py)."""
    log = (stack.data_dir / "api.log").open("ab")
    stack.logs.append(stack.data_dir / "api.log")
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "tests.reliability.stuck_serve",
            "serve",
            "--worker-threads",
            "1",
            "--port",
            str(stack.port),
            "--log-level",
            "warning",
        ],
        env=stack.env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    log.close()
    end = time.monotonic() + 60
    while time.monotonic() < end:
        assert process.poll() is None, stack.log_text()
        try:
            if httpx.get(f"{stack.base_url}/readyz", timeout=2).status_code == 200:
                return process
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise AssertionError(stack.log_text())


def test_kill_9_takes_the_worker_and_sigterm_ends_serve_with_a_stuck_thread(
    tmp_path: Path,
) -> None:
    """`kill -9` of serve: its worker goes too, and the restart has one worker. Then, with a
    compute thread stuck for good (the fake solver), the request is 504 by its deadline,
    `/readyz` says jammed, `/healthz` still answers, and SIGTERM ends serve (and its worker)
    within seconds."""
    stack = Stack(tmp_path, env={"CDPR_REQUEST_DEADLINE_SECONDS": str(DEADLINE)})
    process = _serve_stuck(stack)
    try:
        first = _children(process.pid)
        assert len(first) == 1, first
        os.kill(process.pid, signal.SIGKILL)  # serve alone, not its process group
        process.wait(10)
        start = time.monotonic()
        assert _wait_gone(first[0], 10), "the worker is an orphan"
        print(f"worker gone {time.monotonic() - start:.2f} s after kill -9 of serve")
        process = _serve_stuck(stack)
        workers = _children(process.pid)
        assert len(workers) == 1 and workers[0] != first[0], workers
        # Registration's checks and report are solves too: bounded, the robot stored unchecked.
        start = time.monotonic()
        registered = stack.call("POST", "/api/v1/robots", 201, json=many_cables(8)).json()
        assert time.monotonic() - start < DEADLINE + 1.0
        assert registered["physics_report"] is None and registered["statics"] == "coupled"
        robot = registered["id"]
        start = time.monotonic()
        stuck = stack.client.post(
            f"/api/v1/robots/{robot}/ik", json={"poses": slow_poses(50), "cable_model": "straight"}
        )
        seconds = time.monotonic() - start
        assert stuck.status_code == 504, stuck.text
        assert seconds < DEADLINE + 1.0
        ready = httpx.get(f"{stack.base_url}/readyz", timeout=5)
        print(
            f"stuck solve: 504 after {seconds:.2f} s; /readyz {ready.status_code} "
            f"{ready.json().get('checks')}"
        )
        assert ready.status_code == 503 and ready.json()["checks"]["compute"].startswith("jammed")
        status, took = _probe(stack)
        assert status == 200 and took <= HEALTHZ_LIMIT
        start = time.monotonic()
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=40)
        stopped = time.monotonic() - start
        print(
            f"serve with a stuck thread exited {stopped:.2f} s after SIGTERM "
            f"(code {process.returncode})"
        )
        assert stopped < 10.0, stack.log_text()
        # The whole log (log_text shows its tail, which the stuck threads' stacks fill).
        assert "did not stop with the server" in (stack.data_dir / "api.log").read_text()
        assert _wait_gone(workers[0], 10), "the worker outlived serve"
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
        stack.client.close()
