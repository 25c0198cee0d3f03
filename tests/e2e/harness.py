"""A real deployment on this machine for end-to-end tests: the API (``cdpr-sag serve
--no-worker``) and any number of worker processes (``cdpr-sag worker``), each its own process
group so a test can SIGKILL one, on a fresh data directory (SQLite + SqliteHuey) or on the
PostgreSQL database and Redis prefix it is given."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import httpx

CLI = [sys.executable, "-m", "cdpr_cli"]
TERMINAL = ("succeeded", "failed", "cancelled")


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class Stack:
    """``env`` adds to the environment of every process (CDPR_DATABASE_URL, CDPR_QUEUE_URL…)."""

    def __init__(self, data_dir: Path, env: dict[str, str] | None = None) -> None:
        self.data_dir = data_dir
        self.token = f"cdpr_e2e-{uuid.uuid4().hex}"
        base = {k: v for k, v in os.environ.items() if not k.startswith("CDPR_")}
        base.update(
            {
                "CDPR_DATA_DIR": str(data_dir),
                "CDPR_BOOTSTRAP_TOKEN": self.token,
                "CDPR_QUEUE_NAME": f"cdpr-e2e-{uuid.uuid4().hex[:8]}",
                "CDPR_JOB_HEARTBEAT_SECONDS": "0.5",
                "CDPR_JOB_STALE_SECONDS": "4",
                "CDPR_REAPER_INTERVAL_SECONDS": "1",
                "CDPR_JOB_REQUEUE_SECONDS": "20",
                "OPENBLAS_NUM_THREADS": "1",
                "PYTHONUNBUFFERED": "1",
            }
        )
        base.update(env or {})
        self.env = base
        self.port = free_port()
        self.base_url = f"http://127.0.0.1:{self.port}"
        self.api: subprocess.Popen[bytes] | None = None
        self.workers: list[subprocess.Popen[bytes]] = []
        self.logs: list[Path] = []
        self.client = httpx.Client(
            base_url=self.base_url, timeout=60, headers={"Authorization": f"Bearer {self.token}"}
        )

    # -- processes -------------------------------------------------------------------------
    def _spawn(
        self,
        args: list[str],
        log_name: str,
        *,
        env: dict[str, str] | None = None,
        cwd: Path | None = None,
    ) -> subprocess.Popen[bytes]:
        log = self.data_dir / f"{log_name}.log"
        self.logs.append(log)
        handle = log.open("ab")
        process = subprocess.Popen(
            [*CLI, *args],
            env={**self.env, **(env or {})},
            cwd=cwd,
            stdout=handle,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        handle.close()
        return process

    def start_api(self, *, with_worker: bool = False) -> None:
        """``cdpr-sag serve``; ``with_worker``: with its own background worker, as `make run`
        (else workers are started apart, :meth:`start_worker`)."""
        worker = ["--worker-threads", "1"] if with_worker else ["--no-worker"]
        self.api = self._spawn(
            ["serve", *worker, "--port", str(self.port), "--log-level", "warning"], "api"
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.api.poll() is not None:
                raise RuntimeError(f"the API exited:\n{self.log_text()}")
            try:
                if httpx.get(f"{self.base_url}/readyz", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise RuntimeError(f"the API did not get ready:\n{self.log_text()}")

    def start_worker(
        self, threads: int = 1, *, env: dict[str, str] | None = None, cwd: Path | None = None
    ) -> subprocess.Popen[bytes]:
        """A worker process; ``env`` adds to (or overrides) the stack's environment and ``cwd``
        is its working directory (another "host": its own data directory and folder)."""
        worker = self._spawn(
            ["worker", "--threads", str(threads)], f"worker-{len(self.workers)}", env=env, cwd=cwd
        )
        self.workers.append(worker)
        return worker

    def kill(self, process: subprocess.Popen[bytes], sig: int = signal.SIGKILL) -> None:
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            return
        process.wait(timeout=30)

    def stop(self) -> None:
        for process in [*self.workers, *([self.api] if self.api else [])]:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGINT)
        for process in [*self.workers, *([self.api] if self.api else [])]:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.kill(process)
        self.client.close()

    def log_text(self) -> str:
        return "\n".join(
            f"== {log.name}\n{log.read_text(errors='replace')[-4000:]}"
            for log in self.logs
            if log.exists()
        )

    # -- HTTP helpers ------------------------------------------------------------------------
    def call(
        self, method: str, path: str, expect: int | Iterable[int] = 200, **kwargs: Any
    ) -> httpx.Response:
        response = self.client.request(method, path, **kwargs)
        expected = {expect} if isinstance(expect, int) else set(expect)
        assert response.status_code in expected, (response.status_code, response.text)
        return response

    def job(self, job_id: str) -> dict[str, Any]:
        return dict(self.call("GET", f"/api/v1/jobs/{job_id}").json())

    def wait_job(
        self,
        job_id: str,
        statuses: Iterable[str] = TERMINAL,
        *,
        timeout: float = 120,
        predicate: Any = None,
    ) -> dict[str, Any]:
        """Poll until the job is in one of ``statuses`` (and ``predicate(job)`` holds)."""
        wanted = set(statuses)
        deadline = time.monotonic() + timeout
        job: dict[str, Any] = {}
        while time.monotonic() < deadline:
            job = self.job(job_id)
            if job["status"] in wanted and (predicate is None or predicate(job)):
                return job
            if job["status"] in TERMINAL and job["status"] not in wanted:
                break
            time.sleep(0.2)
        raise AssertionError(
            f"job {job_id} is {job.get('status')} (wanted {wanted}): {job}\n{self.log_text()}"
        )
