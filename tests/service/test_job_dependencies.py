"""A job that waits for another: a training given a dataset that is still being generated
runs once the dataset's job succeeded, and fails, saying why, when that job fails or is
cancelled; the reaper neither re-enqueues a waiting job nor forgets a released one. And job ids
by unique prefix."""

from __future__ import annotations

from collections.abc import Callable
from datetime import timedelta

import pytest
from sqlalchemy import update
from starlette.testclient import TestClient

from service.db.engine import Database
from service.db.tables import Job, utc_now
from service.jobs import repository
from service.keys import service as keys_service
from service.kit.settings import Settings
from tests.service.conftest import JobQueue, Team, assert_problem
from tests.service.test_jobs import fake_kinds  # noqa: F401 (the fake job kinds, autouse)
from workers import runner
from workers.reaper import reap_once

DATASET = {"n_train": 60, "n_check": 10, "sampling": "sobol", "seed": 3}
ANFIS = {"mfs_per_input": 2, "epochs": 2}


@pytest.fixture
def settings(make_settings: Callable[..., Settings]) -> Settings:
    return make_settings(
        job_heartbeat_seconds=0.05, job_stale_seconds=5.0, job_requeue_seconds=60.0
    )


def _jobs(
    database: Database, team: Team, kind: str = "quick", depends_on: str | None = None
) -> str:
    with database.write() as session:
        team_id = keys_service.ensure_team(session, team.name).id
        return repository.create(
            session,
            team_id=team_id,
            kind=kind,
            params={},
            submitted_by=None,
            max_attempts=3,
            depends_on=depends_on,
        ).id


def _status(database: Database, job_id: str) -> tuple[str, str | None]:
    with database.read_session() as session:
        job = session.get(Job, job_id)
        assert job is not None
        return job.status, job.error


def test_a_dependent_job_runs_only_after_its_dependency_succeeded(
    database: Database, team: Team, settings: Settings
) -> None:
    first = _jobs(database, team)
    second = _jobs(database, team, depends_on=first)
    assert runner.execute(database, settings, second) == "skipped"
    assert _status(database, second) == ("queued", None)
    assert repository.ready_dependents(database, first) == []
    released: list[str] = []
    assert runner.execute(database, settings, first, enqueue=released.append) == "succeeded"
    assert released == [second]
    assert runner.execute(database, settings, second) == "succeeded"


@pytest.mark.parametrize("ending", ["failed", "cancelled"])
def test_a_dependent_job_fails_when_its_dependency_does_not_succeed(
    database: Database, team: Team, settings: Settings, ending: str
) -> None:
    first = _jobs(database, team, kind="refuses" if ending == "failed" else "quick")
    second = _jobs(database, team, depends_on=first)
    third = _jobs(database, team, depends_on=second)  # a chain fails link by link
    if ending == "failed":
        assert runner.execute(database, settings, first) == "failed"
    else:
        with database.write() as session:
            job = session.get(Job, first)
            assert job is not None
            repository.request_cancel(session, job)
    status, error = _status(database, second)
    assert status == "failed"
    assert error is not None and f"job {first} it waited for {ending}" in error
    if ending == "failed":
        assert "feasible points could not be found" in error  # the dependency's own reason
    status, error = _status(database, third)
    assert status == "failed" and error is not None and f"job {second}" in error
    assert runner.execute(database, settings, second) == "skipped"


def test_a_job_submitted_after_its_dependency_failed_fails_at_its_claim(
    database: Database, team: Team, settings: Settings
) -> None:
    first = _jobs(database, team, kind="refuses")
    assert runner.execute(database, settings, first) == "failed"
    late = _jobs(database, team, depends_on=first)  # the race: it read "running" before
    assert runner.execute(database, settings, late) == "skipped"
    status, error = _status(database, late)
    assert status == "failed" and error is not None and first in error


def test_the_reaper_leaves_waiting_jobs_alone_and_recovers_released_ones(
    database: Database, team: Team, settings: Settings
) -> None:
    first = _jobs(database, team)
    second = _jobs(database, team, depends_on=first)
    old = utc_now() - timedelta(seconds=settings.job_requeue_seconds + 5)
    with database.write() as session:
        session.execute(update(Job).where(Job.id.in_([first, second])).values(enqueued_at=old))
    enqueued: list[str] = []
    # Other tests' jobs share the table: look at these two only. The waiting job has no
    # message and needs none; its dependency's lost message is sent again.
    again = reap_once(database, settings, enqueued.append)
    assert first in again and second not in again
    assert runner.execute(database, settings, first) == "succeeded"  # no enqueue given
    with database.write() as session:
        session.execute(update(Job).where(Job.id == second).values(enqueued_at=old))
    assert second in reap_once(database, settings, enqueued.append)
    assert runner.execute(database, settings, second) == "succeeded"


@pytest.mark.parametrize("order", ["dataset first", "training first"])
def test_training_on_a_dataset_still_being_generated_waits_for_it(
    client: TestClient, team: Team, job_queue: JobQueue, order: str
) -> None:
    """The README's sequence: the dataset request answers at once, the training is accepted
    and runs when the data are there, whichever message a worker takes first."""
    write = team.headers("write")
    assert client.post("/api/v1/robots/presets/paper", headers=write).status_code == 201
    dataset = client.post("/api/v1/robots/paper/datasets", json=DATASET, headers=write).json()
    response = client.post(
        "/api/v1/models",
        headers=write,
        json={
            "name": "waits",
            "robot_id": "paper",
            "dataset_id": dataset["dataset_id"],
            "anfis": ANFIS,
        },
    )
    assert response.status_code == 202, response.text
    submitted = response.json()
    assert submitted["waits_for"] == dataset["job_id"]
    job = client.get(f"/api/v1/jobs/{submitted['job_id']}", headers=write).json()
    assert job["status"] == "queued" and job["depends_on"] == dataset["job_id"]
    if order == "training first":
        job_queue.pending.reverse()
    outcomes = job_queue.run()
    assert outcomes[dataset["job_id"]] == "succeeded"
    job = client.get(f"/api/v1/jobs/{submitted['job_id']}", headers=write).json()
    assert job["status"] == "succeeded" and job["result"]["version"] == 1


def test_training_on_a_cancelled_dataset_fails_saying_so(
    client: TestClient, team: Team, job_queue: JobQueue
) -> None:
    write = team.headers("write")
    client.post("/api/v1/robots/presets/paper", headers=write)
    dataset = client.post("/api/v1/robots/paper/datasets", json=DATASET, headers=write).json()
    training = client.post(
        "/api/v1/models",
        headers=write,
        json={
            "name": "orphan",
            "robot_id": "paper",
            "dataset_id": dataset["dataset_id"],
            "anfis": ANFIS,
        },
    ).json()
    assert client.post(f"/api/v1/jobs/{dataset['job_id']}/cancel", headers=write).status_code == 202
    job = client.get(f"/api/v1/jobs/{training['job_id']}", headers=write).json()
    assert job["status"] == "failed"
    assert f"the dataset job {dataset['job_id']} it waited for cancelled" in job["error"]
    # A dataset that will never be ready is refused at once (409, saying why).
    problem = assert_problem(
        client.post(
            "/api/v1/models",
            headers=write,
            json={
                "name": "orphan",
                "robot_id": "paper",
                "dataset_id": dataset["dataset_id"],
                "anfis": ANFIS,
            },
        ),
        409,
    )
    assert "cancelled" in problem["detail"]
    job_queue.run()


def test_jobs_are_found_by_a_unique_prefix_of_their_id(
    client: TestClient, database: Database, team: Team
) -> None:
    job_id = _jobs(database, team)
    read = team.headers("read")
    found = client.get(f"/api/v1/jobs/{job_id[:8]}", headers=read)
    assert found.status_code == 200 and found.json()["id"] == job_id
    assert client.get(f"/api/v1/jobs/{job_id[:8].upper()}", headers=read).json()["id"] == job_id
    problem = assert_problem(client.get("/api/v1/jobs/00000000", headers=read), 404)
    assert (
        "starting with '00000000'" in problem["detail"] and "GET /api/v1/jobs" in problem["detail"]
    )
    assert_problem(client.get(f"/api/v1/jobs/{job_id[:7]}", headers=read), 422, field="job_id")
    with database.write() as session:  # two ids that share their first 8 characters
        team_id = keys_service.ensure_team(session, team.name).id
        for tail in ("a", "b"):
            session.add(
                Job(
                    id=f"abcdef01-0000-4000-8000-00000000000{tail}",
                    team_id=team_id,
                    kind="quick",
                    status="queued",
                    params={},
                    attempts=0,
                    max_attempts=1,
                    cancel_requested=False,
                    created_at=utc_now(),
                )
            )
    problem = assert_problem(client.get("/api/v1/jobs/abcdef01", headers=read), 422, field="job_id")
    assert "several jobs" in problem["detail"]
    cancelled = client.post(
        "/api/v1/jobs/abcdef01-0000-4000-8000-00000000000a/cancel", headers=team.headers("write")
    )
    assert cancelled.status_code == 202
