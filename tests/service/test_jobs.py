"""The jobs table: atomic claims, leases, the reaper, cancel, and the runner's endings.

Handlers here are test doubles registered under fake kinds (``kinds.HANDLERS`` is patched);
the real kinds (datasets, training) are tested with their domains and end to end.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from datetime import timedelta
from typing import Any

import pytest
from sqlalchemy import select, update
from starlette.testclient import TestClient

from service.db.engine import Database
from service.db.tables import Job, JobArtifact, utc_now
from service.jobs import repository
from service.jobs.context import JobContext, JobFailed
from service.keys import service as keys_service
from service.kit.settings import Settings
from tests.service.conftest import Team, assert_problem
from workers import kinds, runner
from workers.reaper import reap_once

# -- handlers of the fake kinds -----------------------------------------------------------


def _artifact(job_id: str, name: str) -> Callable[[Any], dict[str, Any]]:
    def commit(session: Any) -> dict[str, Any]:
        session.add(JobArtifact(job_id=job_id, name=name, media_type="text/plain", data=b"x"))
        return {"artifact": name}

    return commit


def quick(ctx: JobContext) -> Callable[[Any], dict[str, Any]]:
    ctx.progress(fraction=1.0)
    return _artifact(ctx.job_id, "quick")


def slow(ctx: JobContext) -> Callable[[Any], dict[str, Any]]:
    """Runs ``params['steps']`` steps of ``params['sleep']`` s, reporting progress each step."""
    steps = int(ctx.params.get("steps", 50))
    for step in range(steps):
        time.sleep(float(ctx.params.get("sleep", 0.05)))
        ctx.progress(fraction=(step + 1) / steps, step=step + 1)
    return _artifact(ctx.job_id, "slow")


def refuses(ctx: JobContext) -> Callable[[Any], dict[str, Any]]:
    raise JobFailed("`n_train` feasible points could not be found in 10 draws")


def crashes(ctx: JobContext) -> Callable[[Any], dict[str, Any]]:
    raise KeyError("boom")


@pytest.fixture(autouse=True)
def fake_kinds(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    for name in ("quick", "slow", "refuses", "crashes"):
        monkeypatch.setitem(kinds.HANDLERS, name, globals()[name])
    yield


@pytest.fixture
def settings(make_settings: Callable[..., Settings]) -> Settings:
    return make_settings(
        job_heartbeat_seconds=0.05, job_stale_seconds=5.0, job_requeue_seconds=60.0
    )


def _team_id(database: Database, team: Team) -> str:
    with database.write() as session:
        return keys_service.ensure_team(session, team.name).id


def _job(
    database: Database, team: Team, kind: str = "quick", max_attempts: int = 3, **params: Any
) -> str:
    with database.write() as session:
        job = repository.create(
            session,
            team_id=_team_id(database, team),
            kind=kind,
            params=params,
            submitted_by=None,
            max_attempts=max_attempts,
        )
        return job.id


def _row(database: Database, job_id: str) -> Job:
    with database.read_session() as session:
        return session.scalars(select(Job).where(Job.id == job_id)).one()


def _artifacts(database: Database, job_id: str) -> int:
    with database.read_session() as session:
        return len(session.scalars(select(JobArtifact).where(JobArtifact.job_id == job_id)).all())


# -- claims and leases ----------------------------------------------------------------------


def test_exactly_one_of_many_concurrent_claims_wins(database: Database, team: Team) -> None:
    job_id = _job(database, team)
    barrier = threading.Barrier(8)
    claims: list[repository.Claim | None] = []

    def contend(index: int) -> None:
        barrier.wait()
        claims.append(repository.claim(database, job_id, f"worker-{index}"))

    threads = [threading.Thread(target=contend, args=(i,)) for i in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    winners = [claim for claim in claims if claim is not None]
    assert len(claims) == 8 and len(winners) == 1
    row = _row(database, job_id)
    assert row.status == "running" and row.attempts == 1 and row.lease == winners[0].lease


def test_a_stale_lease_can_neither_beat_nor_finish(database: Database, team: Team) -> None:
    job_id = _job(database, team)
    claim = repository.claim(database, job_id, "w")
    assert claim is not None
    assert repository.heartbeat(database, job_id, "not-the-lease") == "lost"
    assert not repository.finish(database, job_id, "not-the-lease", _artifact(job_id, "a"))
    assert _artifacts(database, job_id) == 0 and _row(database, job_id).status == "running"
    assert repository.heartbeat(database, job_id, claim.lease, {"fraction": 0.5}) == "ok"
    assert repository.finish(database, job_id, claim.lease, _artifact(job_id, "a"))
    row = _row(database, job_id)
    assert (row.status, row.result, row.progress) == (
        "succeeded",
        {"artifact": "a"},
        {"fraction": 0.5},
    )
    assert _artifacts(database, job_id) == 1
    # A finished job cannot be claimed again (a duplicate message is a no-op).
    assert repository.claim(database, job_id, "w2") is None


# -- the runner ---------------------------------------------------------------------------------


def test_runner_commits_the_result_with_succeeded(
    database: Database, team: Team, settings: Settings
) -> None:
    job_id = _job(database, team)
    assert runner.execute(database, settings, job_id) == "succeeded"
    assert runner.execute(database, settings, job_id) == "skipped"
    row = _row(database, job_id)
    assert row.status == "succeeded" and row.finished_at is not None and row.attempts == 1
    assert row.progress == {"fraction": 1.0} and _artifacts(database, job_id) == 1


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("refuses", "`n_train` feasible points could not be found in 10 draws"),
        ("crashes", "internal error (KeyError): 'boom'"),
    ],
)
def test_runner_fails_a_job_whose_handler_raises(
    database: Database, team: Team, settings: Settings, kind: str, message: str
) -> None:
    job_id = _job(database, team, kind=kind)
    assert runner.execute(database, settings, job_id) == "failed"
    row = _row(database, job_id)
    assert row.status == "failed" and row.error == message and row.result is None


def test_a_running_job_stops_at_its_next_progress_after_cancel(
    database: Database, team: Team, settings: Settings
) -> None:
    job_id = _job(database, team, kind="slow", steps=400, sleep=0.01)
    outcome: list[str] = []
    thread = threading.Thread(
        target=lambda: outcome.append(runner.execute(database, settings, job_id))
    )
    thread.start()
    deadline = time.monotonic() + 10
    while (_row(database, job_id).progress or {}).get("step", 0) < 3:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    with database.write() as session:
        repository.request_cancel(session, session.get_one(Job, job_id))
    thread.join(timeout=10)
    assert outcome == ["cancelled"]
    row = _row(database, job_id)
    assert row.status == "cancelled" and row.progress is not None
    assert row.progress["step"] < 400 and _artifacts(database, job_id) == 0


def test_heartbeats_arrive_while_a_handler_computes(
    database: Database, team: Team, settings: Settings
) -> None:
    job_id = _job(database, team, kind="slow", steps=1, sleep=0.6)
    beats: list[Any] = []
    thread = threading.Thread(target=runner.execute, args=(database, settings, job_id))
    thread.start()
    while thread.is_alive():
        beats.append(_row(database, job_id).heartbeat_at)
        time.sleep(0.05)
    # No progress call for 0.6 s, yet the heartbeat moved (the heartbeat thread).
    assert len({beat for beat in beats if beat is not None}) >= 3


# -- the reaper -------------------------------------------------------------------------------


def _age_heartbeat(database: Database, job_id: str, seconds: float) -> None:
    with database.write() as session:
        session.execute(
            update(Job)
            .where(Job.id == job_id)
            .values(heartbeat_at=utc_now() - timedelta(seconds=seconds))
        )


def test_reaper_requeues_a_job_whose_worker_vanished(
    database: Database, team: Team, settings: Settings
) -> None:
    job_id = _job(database, team)
    claim = repository.claim(database, job_id, "dead-worker")
    assert claim is not None
    enqueued: list[str] = []
    assert job_id not in reap_once(database, settings, enqueued.append)  # fresh heartbeat
    _age_heartbeat(database, job_id, 60)
    assert job_id in reap_once(database, settings, enqueued.append)
    assert job_id in enqueued
    row = _row(database, job_id)
    assert row.status == "queued" and row.lease is None and row.attempts == 1
    # The dead worker, were it to come back, cannot commit anything any more.
    assert not repository.finish(database, job_id, claim.lease, _artifact(job_id, "late"))
    assert runner.execute(database, settings, job_id) == "succeeded"
    row = _row(database, job_id)
    assert row.attempts == 2 and _artifacts(database, job_id) == 1


def test_reaper_gives_up_after_max_attempts(
    database: Database, team: Team, settings: Settings
) -> None:
    job_id = _job(database, team, max_attempts=2)
    for _attempt in range(2):
        assert repository.claim(database, job_id, "dies") is not None
        _age_heartbeat(database, job_id, 60)
        reap_once(database, settings, lambda _id: None)
    row = _row(database, job_id)
    assert row.status == "failed" and row.attempts == 2
    assert row.error is not None and "gave up after 2 attempts" in row.error


def test_reaper_cancels_a_lost_job_whose_cancel_was_requested(
    database: Database, team: Team, settings: Settings
) -> None:
    job_id = _job(database, team)
    assert repository.claim(database, job_id, "dies") is not None
    with database.write() as session:
        repository.request_cancel(session, session.get_one(Job, job_id))
    _age_heartbeat(database, job_id, 60)
    assert job_id not in reap_once(database, settings, lambda _id: None)
    assert _row(database, job_id).status == "cancelled"


def test_reaper_enqueues_a_queued_job_whose_message_was_lost(
    database: Database, team: Team, settings: Settings
) -> None:
    job_id = _job(database, team)
    assert job_id not in reap_once(database, settings, lambda _id: None)
    with database.write() as session:
        session.execute(
            update(Job)
            .where(Job.id == job_id)
            .values(enqueued_at=utc_now() - timedelta(seconds=600))
        )
    assert job_id in reap_once(database, settings, lambda _id: None)
    assert job_id not in reap_once(database, settings, lambda _id: None)  # once per period


# -- HTTP ---------------------------------------------------------------------------------------


def test_jobs_api_lists_reads_and_cancels(
    client: TestClient,
    database: Database,
    team: Team,
    make_team: Callable[[], Team],
    settings: Settings,
) -> None:
    done = _job(database, team)
    runner.execute(database, settings, done)
    queued = [_job(database, team, kind="slow") for _ in range(3)]
    listed = client.get("/api/v1/jobs", headers=team.headers("read")).json()
    assert listed["total"] == 4 and [item["id"] for item in listed["items"]][:1] == [queued[-1]]
    page = client.get(
        "/api/v1/jobs?status=queued&limit=2&offset=1", headers=team.headers("read")
    ).json()
    assert page["total"] == 3 and len(page["items"]) == 2
    assert {item["status"] for item in page["items"]} == {"queued"}
    assert all(item["params"] is None for item in page["items"])
    one = client.get(f"/api/v1/jobs/{done}", headers=team.headers("read")).json()
    assert one["status"] == "succeeded" and one["result"] == {"artifact": "quick"}
    assert one["attempts"] == 1 and one["finished_at"] is not None and one["params"] == {}

    cancelled = client.post(f"/api/v1/jobs/{queued[0]}/cancel", headers=team.headers("write"))
    assert cancelled.status_code == 202 and cancelled.json()["status"] == "cancelled"
    assert runner.execute(database, settings, queued[0]) == "skipped"
    assert_problem(client.post(f"/api/v1/jobs/{done}/cancel", headers=team.headers("write")), 409)
    assert_problem(
        client.post(f"/api/v1/jobs/{queued[1]}/cancel", headers=team.headers("read")), 403
    )
    other = make_team()
    assert_problem(client.get(f"/api/v1/jobs/{done}", headers=other.headers()), 404)
    assert_problem(client.post(f"/api/v1/jobs/{done}/cancel", headers=other.headers()), 404)
    assert client.get("/api/v1/jobs", headers=other.headers()).json()["total"] == 0
    assert_problem(
        client.get("/api/v1/jobs/not-an-id", headers=team.headers()), 422, field="job_id"
    )
    assert_problem(
        client.get("/api/v1/jobs?status=done", headers=team.headers()), 422, field="status"
    )


def test_reaper_leaves_queued_jobs_alone_while_the_queue_holds_their_messages(
    database: Database, team: Team, settings: Settings
) -> None:
    job_id = _job(database, team)
    with database.write() as session:
        session.execute(
            update(Job)
            .where(Job.id == job_id)
            .values(enqueued_at=utc_now() - timedelta(seconds=600))
        )
    # Jobs other tests of the session left running are recovered first (failing a job fails
    # the jobs that wait for it, e.g. a training's scoring job), so the count below holds.
    reap_once(database, settings, lambda _id: None, lambda: 10**9)
    with database.read_session() as session:
        # Queued jobs that wait for another job's end have no message: not counted (as the
        # reaper does); other tests of the session may leave some (a scoring job whose
        # training never ran).
        ready = (Job.depends_on.is_(None)) | Job.depends_on.in_(
            select(Job.id).where(Job.status.in_(["succeeded", "failed", "cancelled"]))
        )
        queued = len(
            session.scalars(
                select(Job.id).where(Job.status == "queued", Job.cancel_requested.is_(False), ready)
            ).all()
        )
    # As many messages waiting as queued jobs: none is lost, nothing is enqueued again.
    assert job_id not in reap_once(database, settings, lambda _id: None, lambda: queued)
    assert job_id in reap_once(database, settings, lambda _id: None, lambda: queued - 1)


def test_a_finish_that_meets_a_busy_database_is_retried(
    database: Database, team: Team, settings: Settings, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sqlalchemy.exc import OperationalError

    real_finish = repository.finish
    failures = {"left": 2}

    def flaky(*args: Any, **kwargs: Any) -> bool:
        if failures["left"]:
            failures["left"] -= 1
            raise OperationalError("COMMIT", {}, Exception("database is locked"))
        return real_finish(*args, **kwargs)

    monkeypatch.setattr(runner.repository, "finish", flaky)
    monkeypatch.setattr(runner.time, "sleep", lambda _seconds: None)
    job_id = _job(database, team)
    assert runner.execute(database, settings, job_id) == "succeeded"
    assert _row(database, job_id).status == "succeeded" and _artifacts(database, job_id) == 1

    # A database that stays unavailable: the job is not failed; it waits for the reaper.
    failures["left"] = 10**6
    job_id = _job(database, team)
    assert runner.execute(database, settings, job_id) == "lost"
    row = _row(database, job_id)
    assert row.status == "running" and row.error is None and _artifacts(database, job_id) == 0


def test_artifacts_are_read_back_in_chunks(database: Database, team: Team) -> None:
    job_id = _job(database, team)
    data = bytes(range(256)) * 41 + b"tail"
    with database.write() as session:
        session.add(
            JobArtifact(job_id=job_id, name="blob.bin", media_type="application/x", data=data)
        )
    with database.read_session() as session:
        assert repository.artifacts(session, job_id) == [("blob.bin", "application/x", len(data))]
    for chunk in (7, 256, len(data), 10 * len(data)):
        parts = list(repository.artifact_bytes(database, job_id, "blob.bin", len(data), chunk))
        assert b"".join(parts) == data
        assert len(parts) == -(-len(data) // chunk)


def test_the_huey_task_runs_the_job_and_stores_no_result(
    database: Database, team: Team, settings: Settings, tmp_path: Any
) -> None:
    from huey import SqliteHuey

    from service.jobs.queue import make_enqueue
    from workers.tasks import bind

    huey = SqliteHuey(name="jobs-test", filename=str(tmp_path / "queue.sqlite3"))
    assert bind(huey, settings, database) is bind(huey, settings, database)  # idempotent
    enqueue = make_enqueue(settings, huey)
    job_id = _job(database, team)
    enqueue(job_id)
    enqueue(job_id)  # a duplicate message is harmless
    assert huey.pending_count() == 2
    for _ in range(2):
        task = huey.dequeue()
        assert task is not None
        huey.execute(task)
    row = _row(database, job_id)
    assert row.status == "succeeded" and row.attempts == 1
    assert huey.result_count() == 0
