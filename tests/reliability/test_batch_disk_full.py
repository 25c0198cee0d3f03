"""Issue 23, item 8: a full disk during a trajectory batch is the storage's fault, handled as a
dataset's (the job waits, its progress `waiting_for_storage`, and goes on once there is space,
or fails saying the storage stayed full), never a crash; its files are under the data dir."""

from __future__ import annotations

import errno
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from starlette.testclient import TestClient

from service.db.engine import Database
from service.kit.settings import Settings
from service.trajectories import batch
from service.trajectories import jobs as batch_jobs
from tests.service.conftest import JobQueue, Team
from workers import runner

PATHS = [
    {"name": "a", "path": {"type": "ellipse", "nodes": 12}},
    {"name": "b", "path": {"type": "ellipse", "nodes": 8, "center": [0.5, 0, 1.5]}},
]


def _submit(client: TestClient, team: Team, queue: JobQueue) -> str:
    submitted = client.post(
        "/api/v1/robots/paper/trajectories/batches",
        json={"paths": PATHS},
        headers=team.headers("write"),
    )
    assert submitted.status_code == 202, submitted.text
    job_id = str(submitted.json()["job_id"])
    if job_id not in queue.pending:  # the app enqueues on the fixture's queue
        queue.pending.append(job_id)
    return job_id


def _artifacts(client: TestClient, team: Team, job_id: str) -> tuple[bytes, bytes]:
    base = f"/api/v1/jobs/{job_id}/artifacts/"
    return tuple(  # type: ignore[return-value]
        client.get(base + name, headers=team.headers("read")).content
        for name in ("results.csv", "results.json")
    )


@pytest.fixture
def full_disk(monkeypatch: pytest.MonkeyPatch) -> Callable[[int], list[dict[str, Any]]]:
    """``full_disk(n)``: the next ``n`` writes of a path fail half-way with ENOSPC (leaving
    bytes behind); the list of progress fields the job reported."""
    monkeypatch.setattr(batch_jobs, "STORAGE_RETRY_SECONDS", 0.02)
    reported: list[dict[str, Any]] = []
    original_progress = runner.RunningJob.progress

    def progress(self: runner.RunningJob, **fields: Any) -> None:
        reported.append(fields)
        original_progress(self, **fields)

    monkeypatch.setattr(runner.RunningJob, "progress", progress)

    def arm(failures: int) -> list[dict[str, Any]]:
        left = [failures]
        original_add = batch.ArtifactWriter.add

        def add(self: batch.ArtifactWriter, *args: Any) -> None:
            if left[0] > 0:
                left[0] -= 1
                self.files["results.csv"].write(b"half a row,")
                self.files["results.json"].write(b'{"half":')
                raise OSError(errno.ENOSPC, "No space left on device")
            original_add(self, *args)

        monkeypatch.setattr(batch.ArtifactWriter, "add", add)
        return reported

    return arm


def test_a_batch_waits_for_space_and_then_stores_exactly_its_results(
    client: TestClient,
    team: Team,
    job_queue: JobQueue,
    full_disk: Callable[[int], list[dict[str, Any]]],
) -> None:
    client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    reference = _submit(client, team, job_queue)
    assert job_queue.run() == {reference: "succeeded"}
    reported = full_disk(3)
    job_id = _submit(client, team, job_queue)
    assert job_queue.run() == {job_id: "succeeded"}
    assert any(fields.get("stage") == "waiting_for_storage" for fields in reported)
    expected_csv, expected_json = _artifacts(client, team, reference)
    got_csv, got_json = _artifacts(client, team, job_id)
    assert got_csv == expected_csv and got_json == expected_json


def test_a_batch_whose_disk_stays_full_fails_saying_so(
    make_settings: Callable[..., Settings],
    database: Database,
    client: TestClient,
    team: Team,
    job_queue: JobQueue,
    full_disk: Callable[[int], list[dict[str, Any]]],
) -> None:
    queue = JobQueue(database, make_settings(job_storage_wait_seconds=0.2))
    full_disk(10_000)
    client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    job_id = _submit(client, team, queue)
    job_queue.pending.remove(job_id)
    assert queue.run() == {job_id: "failed"}
    job = client.get(f"/api/v1/jobs/{job_id}", headers=team.headers("read")).json()
    assert "storage stayed full" in job["error"] and "internal error" not in job["error"]


def test_batch_files_are_written_under_the_data_dir(
    client: TestClient,
    team: Team,
    job_queue: JobQueue,
    data_dir: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    directories: list[str | None] = []
    original = tempfile.TemporaryFile

    def temporary(*args: Any, **kwargs: Any) -> Any:
        directories.append(kwargs.get("dir"))
        return original(*args, **kwargs)

    monkeypatch.setattr(batch.tempfile, "TemporaryFile", temporary)
    client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    job_id = _submit(client, team, job_queue)
    assert job_queue.run() == {job_id: "succeeded"}
    assert directories and all(d == str(data_dir / "tmp") for d in directories), directories
