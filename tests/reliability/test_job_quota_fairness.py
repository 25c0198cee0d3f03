"""Issue 23, item 11 (jobs): a per-team quota on queued jobs and on their estimated compute
(429 problem+json naming the quota, with Retry-After), and a fair claim across teams (a worker
given a job of a team that already runs one takes the least served team's oldest job first)."""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from starlette.testclient import TestClient

from service.db import migrate
from service.db.engine import Database, make_engine
from service.db.tables import Job, Team
from service.jobs import repository
from service.kit.settings import Settings
from tests.service.conftest import (
    POSTGRES_URL,
    JobQueue,
    _fresh_postgres_database,
    assert_problem,
)
from tests.service.conftest import Team as ApiTeam
from workers import runner

BATCH = {"paths": [{"path": {"type": "ellipse", "nodes": 4}}]}


def _batch(client: TestClient, team: ApiTeam) -> Any:
    return client.post(
        "/api/v1/robots/paper/trajectories/batches", json=BATCH, headers=team.headers("write")
    )


def test_the_queued_job_count_quota_is_429_naming_it(
    make_client: Callable[..., TestClient],
    make_team: Callable[[], ApiTeam],
    job_queue: JobQueue,
) -> None:
    client = make_client(job_team_max_queued=2)
    team, other = make_team(), make_team()
    for who in (team, other):
        client.post("/api/v1/robots/presets/paper", headers=who.headers("write"))
    assert [_batch(client, team).status_code for _ in range(2)] == [202, 202]
    refused = _batch(client, team)
    body = assert_problem(refused, 429, field="CDPR_JOB_TEAM_MAX_QUEUED")
    assert int(refused.headers["Retry-After"]) > 0
    assert "2 jobs queued" in body["detail"]
    assert _batch(client, other).status_code == 202  # another team's quota is its own
    job_queue.run()
    assert _batch(client, team).status_code == 202  # run: the quota is free again


def test_the_queued_compute_quota_is_429_naming_it(
    make_client: Callable[..., TestClient], team: ApiTeam, job_queue: JobQueue
) -> None:
    client = make_client(job_team_max_queued_seconds=1e-6)
    client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    assert _batch(client, team).status_code == 202  # alone, a job may be larger
    assert_problem(_batch(client, team), 429, field="CDPR_JOB_TEAM_MAX_QUEUED_SECONDS")
    job_queue.run()


@pytest.fixture(params=["sqlite"] + (["postgresql"] if POSTGRES_URL else []))
def empty_database(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Database]:
    """A database of its own: the claim looks at every team's queued jobs."""
    drop = None
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'fair.sqlite3'}"
    else:
        assert POSTGRES_URL is not None
        url, drop = _fresh_postgres_database(POSTGRES_URL)
    db = Database(make_engine(url))
    migrate.upgrade(db.engine)
    try:
        yield db
    finally:
        db.dispose()
        if drop is not None:
            drop()


def _jobs(db: Database, team: str, n: int) -> list[str]:
    with db.write() as session:
        row = Team(name=f"{team}-{uuid.uuid4().hex[:6]}")
        session.add(row)
        session.flush()
        ids = []
        for _ in range(n):
            job = repository.create(
                session, team_id=row.id, kind="quick", params={}, submitted_by=None, max_attempts=3
            )
            ids.append(job.id)
        return ids


def test_a_worker_claims_the_least_served_teams_oldest_job(empty_database: Database) -> None:
    db = empty_database
    busy = _jobs(db, "busy", 4)  # one team's backlog, submitted first
    waiting = _jobs(db, "waiting", 2)
    assert repository.claim(db, busy[0], "w1", fair=True).job_id == busy[0]  # type: ignore[union-attr]
    # The next message names the busy team's second job: the waiting team's oldest goes first.
    taken = repository.claim(db, busy[1], "w2", fair=True)
    assert taken is not None and taken.job_id == waiting[0]
    with db.read_session() as session:
        assert session.get_one(Job, busy[1]).status == "queued"
    # Both teams run one now: the job named is as fair as any.
    taken = repository.claim(db, busy[1], "w3", fair=True)
    assert taken is not None and taken.job_id == busy[1]
    # Busy runs two, waiting one: waiting's next job goes before busy's third.
    taken = repository.claim(db, busy[2], "w4", fair=True)
    assert taken is not None and taken.job_id == waiting[1]
    # Without `fair`, a claim is of the job named (as before).
    assert repository.claim(db, busy[3], "w5").job_id == busy[3]  # type: ignore[union-attr]


def test_the_runner_enqueues_again_the_job_it_did_not_take(
    empty_database: Database, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from workers import kinds

    monkeypatch.setitem(kinds.HANDLERS, "quick", lambda ctx: lambda session: {"ran": ctx.job_id})
    db = empty_database
    busy = _jobs(db, "busy", 2)
    waiting = _jobs(db, "waiting", 1)
    assert repository.claim(db, busy[0], "elsewhere") is not None  # busy runs one already
    settings = Settings(data_dir=tmp_path, job_heartbeat_seconds=0.2)
    enqueued: list[str] = []
    assert runner.execute(db, settings, busy[1], enqueue=enqueued.append) == "succeeded"
    assert enqueued == [busy[1]]
    with db.read_session() as session:
        assert session.get_one(Job, waiting[0]).status == "succeeded"
        assert session.get_one(Job, busy[1]).status == "queued"
