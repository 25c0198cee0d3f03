"""A full disk (issue 15, item 6), on a real small filesystem: a tmpfs mounted for the test
(it needs root and `mount`; the tests skip, saying so, where that cannot be done). The service
keeps the embedded default's files (SQLite database, SqliteHuey queue) on it, and a filler file
takes the rest of its space.

What must hold: writes answer 507 problem+json and log what happened; readiness reports the
storage; a job whose result cannot be stored waits, visibly (its progress says so when the
database can still take a small write), and succeeds once space is back, or fails with the
reason after CDPR_JOB_STORAGE_WAIT_SECONDS; nothing is lost; the reaper's log tells the truth.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from starlette.testclient import TestClient

from service.app import create_app
from service.db import migrate
from service.db.engine import Database
from service.jobs import repository as jobs_repository
from service.jobs.queue import build_huey, make_enqueue
from service.keys import service as keys_service
from service.kit import storage
from service.kit.settings import Settings
from tests.service.conftest import assert_problem
from workers import reaper, runner

SIZE_MB = 24


class SmallDisk:
    """A tmpfs of SIZE_MB MiB at ``path``; :meth:`fill` leaves ``leave`` bytes free."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.filler = path / "filler"

    def free_bytes(self) -> int:
        return shutil.disk_usage(self.path).free

    def fill(self, leave: int = 0) -> None:
        with self.filler.open("ab") as handle:
            try:
                while True:
                    handle.write(b"\0" * 65536)
                    handle.flush()
            except OSError:
                pass
        if leave:
            size = self.filler.stat().st_size
            os.truncate(self.filler, max(0, size - leave))
        assert self.free_bytes() <= leave + 65536

    def empty(self) -> None:
        self.filler.unlink(missing_ok=True)


def _mount_problem() -> str | None:
    if os.geteuid() != 0:
        return f"mounting a tmpfs needs root (running as uid {os.geteuid()})"
    if shutil.which("mount") is None:
        return "no `mount` command"
    return None


@pytest.fixture
def disk(tmp_path: Path) -> Iterator[SmallDisk]:
    problem = _mount_problem()
    if problem is not None:
        pytest.skip(f"a full disk needs a small filesystem: {problem}")
    mountpoint = tmp_path / "small-disk"
    mountpoint.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={SIZE_MB}m,mode=0700", "tmpfs", str(mountpoint)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip() or done.returncode}")
    try:
        yield SmallDisk(mountpoint)
    finally:
        storage.faults.clear()
        subprocess.run(["umount", "-l", str(mountpoint)], check=False)


class Deployment:
    """The embedded default on the small disk: an app (with the real SqliteHuey queue), its
    database and an admin token."""

    def __init__(self, disk: SmallDisk, **settings: Any) -> None:
        values: dict[str, Any] = {
            "data_dir": disk.path / "var",
            "job_heartbeat_seconds": 0.2,
            "job_storage_wait_seconds": 30.0,
        }
        values.update(settings)
        self.settings = Settings(**values)
        self.db = Database.from_settings(self.settings)
        migrate.upgrade(self.db.engine)
        with self.db.write_session() as session:
            self.token = keys_service.create_key(
                session, team_name=f"t-{uuid.uuid4().hex[:8]}", scope="admin"
            ).token
            session.commit()
        self.huey = build_huey(self.settings)
        self.client = TestClient(
            create_app(
                self.settings, database=self.db, enqueue=make_enqueue(self.settings, self.huey)
            ),
            raise_server_exceptions=False,
        )
        self.client.__enter__()
        self.headers = {"Authorization": f"Bearer {self.token}"}
        robot = self.client.post("/api/v1/robots/presets/paper", headers=self.headers)
        assert robot.status_code == 201, robot.text
        self.robot_id = str(robot.json()["id"])

    def close(self) -> None:
        self.client.__exit__(None, None, None)
        self.db.dispose()

    def upload(self, rows: int = 50) -> Any:
        csv = "x,y,z,sag_1,sag_2,sag_3,sag_4\n" + "".join(
            f"{i * 1e-3},{-i * 1e-3},1.0,0.01,0.011,0.012,0.013\n" for i in range(rows)
        )
        return self.client.post(
            f"/api/v1/robots/{self.robot_id}/datasets/upload",
            content=csv.encode(),
            headers={**self.headers, "Content-Type": "text/csv"},
        )

    def generate(self, n_train: int = 4000) -> Any:
        return self.client.post(
            f"/api/v1/robots/{self.robot_id}/datasets",
            headers=self.headers,
            json={"n_train": n_train, "n_check": 0, "sampling": "sobol", "seed": 1},
        )

    def job(self, job_id: str) -> dict[str, Any]:
        response = self.client.get(f"/api/v1/jobs/{job_id}", headers=self.headers)
        assert response.status_code == 200, response.text
        return dict(response.json())


@pytest.fixture
def deploy(disk: SmallDisk) -> Iterator[Callable[..., Deployment]]:
    made: list[Deployment] = []

    def build(**settings: Any) -> Deployment:
        deployment = Deployment(disk, **settings)
        made.append(deployment)
        return deployment

    yield build
    disk.empty()
    for deployment in made:
        deployment.close()


def test_writes_on_a_full_disk_are_507_and_logged(
    disk: SmallDisk, deploy: Callable[..., Deployment], caplog: pytest.LogCaptureFixture
) -> None:
    app = deploy()
    disk.fill()
    with caplog.at_level(logging.WARNING):
        for response in (app.upload(rows=20_000), app.generate()):
            body = assert_problem(response, 507)
            assert body["type"] == "/problems/storage-full", body
            assert "full" in body["detail"] and "nothing was stored" in body["detail"]
    assert not [r for r in caplog.records if "unhandled error" in r.getMessage()]
    assert any(
        "storage" in r.getMessage() and "full" in r.getMessage()
        for r in caplog.records
        if r.levelno >= logging.WARNING
    )
    listed = app.client.get("/api/v1/datasets", headers=app.headers).json()
    assert listed["items"] == []  # nothing half-stored
    disk.empty()
    assert app.upload(rows=20_000).status_code == 201


def test_readiness_reports_the_storage(disk: SmallDisk, deploy: Callable[..., Deployment]) -> None:
    app = deploy(min_free_bytes=4 * 1024 * 1024)
    ready = app.client.get("/readyz")
    assert ready.status_code == 200 and ready.json()["checks"]["storage"] == "ok", ready.text
    disk.fill(leave=1024 * 1024)
    problem = assert_problem(app.client.get("/readyz"), 503)
    assert problem["checks"]["storage"].startswith("full"), problem
    assert str(disk.path) in problem["checks"]["storage"] and problem["checks"]["database"] == "ok"
    disk.empty()
    assert app.client.get("/readyz").status_code == 200


def _run_job(app: Deployment, job_id: str) -> tuple[threading.Thread, dict[str, str]]:
    outcome: dict[str, str] = {}

    def run() -> None:
        outcome["outcome"] = runner.execute(app.db, app.settings, job_id)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, outcome


def _wait(predicate: Callable[[], bool], timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError("timed out")


def _submitted(app: Deployment, n_train: int) -> tuple[str, str]:
    response = app.generate(n_train=n_train)
    assert response.status_code == 202, response.text
    return str(response.json()["job_id"]), str(response.json()["dataset_id"])


def test_a_job_whose_result_cannot_be_stored_waits_visibly_then_succeeds(
    disk: SmallDisk, deploy: Callable[..., Deployment]
) -> None:
    app = deploy()
    job_id, dataset_id = _submitted(app, n_train=40_000)  # about 2.2 MB of chunks to store
    disk.fill(leave=256 * 1024)  # room for small writes (progress), not for the result
    thread, outcome = _run_job(app, job_id)
    _wait(lambda: (app.job(job_id).get("progress") or {}).get("stage") == "waiting_for_storage")
    job = app.job(job_id)
    assert job["status"] == "running" and "full" in job["progress"]["reason"], job
    disk.empty()
    thread.join(timeout=60)
    assert outcome == {"outcome": "succeeded"}
    job = app.job(job_id)
    assert job["status"] == "succeeded" and job["progress"].get("stage") != "waiting_for_storage"
    dataset = app.client.get(f"/api/v1/datasets/{dataset_id}", headers=app.headers).json()
    assert dataset["status"] == "ready" and dataset["n_train"] == 40_000  # nothing lost


def test_a_job_fails_with_the_reason_when_space_does_not_come_back(
    disk: SmallDisk, deploy: Callable[..., Deployment]
) -> None:
    app = deploy(job_storage_wait_seconds=1.0)
    job_id, dataset_id = _submitted(app, n_train=40_000)
    disk.fill(leave=256 * 1024)
    thread, outcome = _run_job(app, job_id)
    thread.join(timeout=60)
    assert outcome == {"outcome": "failed"}
    job = app.job(job_id)
    assert job["status"] == "failed", job
    assert "full" in job["error"] and "nothing was stored" in job["error"], job
    disk.empty()
    dataset = app.client.get(f"/api/v1/datasets/{dataset_id}", headers=app.headers).json()
    assert dataset["status"] == "failed" and dataset["error"] == job["error"]


def test_a_queue_on_a_full_disk_fails_the_submission_visibly(
    disk: SmallDisk, deploy: Callable[..., Deployment], tmp_path: Path
) -> None:
    # The database has room (another filesystem); only the queue's file is on the full disk.
    database = tmp_path / "elsewhere" / "cdpr.sqlite3"
    app = deploy(
        database_url=f"sqlite:///{database}", queue_url=f"sqlite:///{disk.path / 'queue.sqlite3'}"
    )
    disk.fill()
    body = assert_problem(app.generate(), 507)
    assert "queue" in body["detail"], body
    jobs = app.client.get("/api/v1/jobs", headers=app.headers).json()["items"]
    assert [job["status"] for job in jobs] == ["failed"] and "queue" in jobs[0]["error"]


def test_the_reaper_does_not_claim_an_enqueue_that_failed(
    disk: SmallDisk,
    deploy: Callable[..., Deployment],
    tmp_path: Path,
    caplog: pytest.LogCaptureFixture,
) -> None:
    database = tmp_path / "elsewhere" / "cdpr.sqlite3"
    app = deploy(
        database_url=f"sqlite:///{database}",
        queue_url=f"sqlite:///{disk.path / 'queue.sqlite3'}",
        job_requeue_seconds=0.01,
    )
    job_id, _ = _submitted(app, n_train=100)
    disk.fill()
    time.sleep(0.05)
    with caplog.at_level(logging.INFO, logger="workers.reaper"):
        reaper.reap_once(app.db, app.settings, make_enqueue(app.settings, app.huey))
    messages = [r.getMessage() for r in caplog.records]
    assert not [m for m in messages if m.startswith("reaper enqueued")], messages
    assert any("could not enqueue" in m and "full" in m and job_id in m for m in messages)
    with app.db.read_session() as session:
        assert (
            jobs_repository.by_id(session, team_id=_team_of(app, job_id), job_id=job_id).status
            == "queued"
        )


def _team_of(app: Deployment, job_id: str) -> str:
    from service.db.tables import Job

    with app.db.read_session() as session:
        job = session.get(Job, job_id)
        assert job is not None
        return str(job.team_id)


# -- the classification of errors, every driver ---------------------------------------------
def test_storage_faults_are_recognised_in_every_driver() -> None:
    import sqlite3

    import psycopg
    import redis
    from sqlalchemy.exc import OperationalError

    full = sqlite3.OperationalError("database or disk is full")
    full.sqlite_errorcode = 13  # type: ignore[attr-defined]
    assert storage.storage_fault(OperationalError("INSERT", {}, full)) is not None
    assert storage.storage_fault(psycopg.errors.DiskFull("could not extend file")) is not None
    assert storage.storage_fault(OSError(28, "No space left on device")) is not None
    oom = redis.exceptions.ResponseError("OOM command not allowed when used memory > 'maxmemory'.")
    assert storage.storage_fault(oom) is not None
    locked = sqlite3.OperationalError("database is locked")
    locked.sqlite_errorcode = 5  # type: ignore[attr-defined]
    assert storage.storage_fault(OperationalError("INSERT", {}, locked)) is None
    assert storage.storage_fault(ValueError("database or disk is full")) is None
