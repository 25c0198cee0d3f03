"""SIGTERM stops `cdpr-sag serve` and `cdpr-sag worker` within a few seconds even while a heavy
computation runs (issue 15, item 2: a coupled workspace kept computing after SIGTERM, only
SIGKILL stopped it). The computation is a coupled solve on a 16-cable robot, which takes
minutes for these poses."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path
from typing import Any

import httpx

from tests.e2e.harness import Stack
from tests.reliability.served import many_cables, slow_poses

STOP_WITHIN = 5.0  # s


def _stop_time(process: Any) -> float:
    start = time.monotonic()
    process.send_signal(signal.SIGTERM)
    try:
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    return time.monotonic() - start


def test_sigterm_stops_serve_during_a_heavy_request(tmp_path: Path) -> None:
    stack = Stack(tmp_path, env={"CDPR_REQUEST_DEADLINE_SECONDS": "600"})
    stack.start_api()
    try:
        robot = stack.call("POST", "/api/v1/robots", 201, json=many_cables(16)).json()["id"]
        answer: dict[str, Any] = {}

        def heavy() -> None:
            try:
                response = stack.client.post(
                    f"/api/v1/robots/{robot}/ik",
                    json={"poses": slow_poses(200), "statics": "coupled"},
                )
                answer["status"] = response.status_code
            except httpx.HTTPError as error:
                answer["error"] = repr(error)

        thread = threading.Thread(target=heavy)
        thread.start()
        time.sleep(1.5)
        assert thread.is_alive(), answer  # still computing
        assert stack.api is not None
        seconds = _stop_time(stack.api)
        thread.join(10)
        print(f"serve stopped {seconds:.2f} s after SIGTERM; the request got {answer}")
        assert seconds < STOP_WITHIN, stack.log_text()
        assert stack.api.returncode == 0
        # The computation was stopped and answered, not left running.
        assert answer.get("status") == 503, answer
    finally:
        stack.stop()


def test_sigterm_stops_a_worker_during_a_heavy_job(tmp_path: Path) -> None:
    stack = Stack(tmp_path)
    stack.start_api()
    try:
        robot = stack.call("POST", "/api/v1/robots", 201, json=many_cables(16)).json()["id"]
        worker = stack.start_worker(threads=1)
        job = stack.call(
            "POST",
            f"/api/v1/robots/{robot}/datasets",
            202,
            json={
                "n_train": 400,
                "statics": "coupled",
                "seed": 1,
                "workspace_box": {"min": [-2, -2, 0.5], "max": [2, 2, 3]},
            },
        ).json()["job_id"]
        stack.wait_job(job, ("running",), timeout=60)
        time.sleep(1.0)
        assert stack.job(job)["status"] == "running"
        seconds = _stop_time(worker)
        print(f"worker stopped {seconds:.2f} s after SIGTERM")
        assert seconds < STOP_WITHIN, stack.log_text()
    finally:
        stack.stop()
