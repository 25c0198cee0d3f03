"""Every state change of a job is one conditional UPDATE, so concurrent workers, reapers and
cancel requests can never both win.

- ``claim``: ``queued`` -> ``running`` with a fresh lease (the one worker that matched wins);
- ``heartbeat`` / ``finish`` / ``fail`` / ``stop``: only while ``running`` under that lease;
- ``reap``: a ``running`` job with a stale heartbeat goes back to ``queued`` (new attempt), or
  ``failed`` after ``max_attempts``, or ``cancelled`` if a cancel was requested;
- ``request_cancel``: ``queued`` -> ``cancelled`` at once; ``running`` gets ``cancel_requested``
  and its worker stops at its next check.

A job may wait for another (``depends_on``: a training for the dataset it is given). It is
claimed only once that job has ``succeeded`` (then :func:`ready_dependents` says which to
enqueue); when that job fails or is cancelled, its queued dependents fail in the same
transaction, saying why (:func:`fail_dependents`), and a claim that finds such a dependency
fails the job too, so no dependent waits for ever.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any, Literal

from sqlalchemy import ColumnElement, and_, delete, exists, func, or_, select, update
from sqlalchemy.orm import Session, aliased

from service.db.engine import Database
from service.db.tables import TERMINAL_STATUSES, Job, JobArtifact, Team, utc_now
from service.jobs.context import Commit
from service.kit.pagination import PageParams, paginate


@dataclass(frozen=True)
class Claim:
    """A job this worker now runs, under ``lease``."""

    job_id: str
    team_id: str
    kind: str
    params: dict[str, Any]
    attempt: int
    lease: str


def create(
    session: Session,
    *,
    team_id: str,
    kind: str,
    params: dict[str, Any],
    submitted_by: str | None,
    max_attempts: int,
    depends_on: str | None = None,
    estimated_seconds: float | None = None,
) -> Job:
    now = utc_now()
    job = Job(
        team_id=team_id,
        kind=kind,
        status="queued",
        params=params,
        attempts=0,
        max_attempts=max_attempts,
        cancel_requested=False,
        submitted_by=submitted_by,
        depends_on=depends_on,
        estimated_seconds=estimated_seconds,
        created_at=now,
        enqueued_at=now,
    )
    session.add(job)
    session.flush()
    return job


def lock_team(session: Session, team_id: str) -> None:
    """Lock the team's row until the transaction ends (PostgreSQL; SQLite's write transactions
    are serial already)."""
    if session.get_bind().dialect.name != "sqlite":
        session.execute(select(Team.id).where(Team.id == team_id).with_for_update())


def queued_load(session: Session, team_id: str) -> tuple[int, float]:
    """How many jobs the team has ``queued``, and their estimated seconds together."""
    count, seconds = session.execute(
        select(func.count(), func.coalesce(func.sum(Job.estimated_seconds), 0.0)).where(
            Job.team_id == team_id, Job.status == "queued"
        )
    ).one()
    return int(count), float(seconds)


def by_id(session: Session, *, team_id: str, job_id: str) -> Job | None:
    return session.scalars(
        select(Job).where(Job.id == job_id, Job.team_id == team_id)
    ).one_or_none()


def by_prefix(session: Session, *, team_id: str, prefix: str, limit: int) -> list[Job]:
    """Up to ``limit`` jobs of the team whose id starts with ``prefix`` (hex digits and `-`,
    so no LIKE wildcard)."""
    return list(
        session.scalars(
            select(Job)
            .where(Job.team_id == team_id, Job.id.like(prefix + "%"))
            .order_by(Job.id)
            .limit(limit)
        ).all()
    )


def page(
    session: Session, *, team_id: str, status: str | None, kind: str | None, page: PageParams
) -> tuple[list[Job], int]:
    """Newest first."""
    condition: ColumnElement[bool] = Job.team_id == team_id
    if status is not None:
        condition = and_(condition, Job.status == status)
    if kind is not None:
        condition = and_(condition, Job.kind == kind)
    return paginate(
        session, select(Job).where(condition).order_by(Job.created_at.desc(), Job.id), page
    )


# -- dependencies -----------------------------------------------------------------------------
def _dependency_in(statuses: tuple[str, ...] | frozenset[str]) -> ColumnElement[bool]:
    """The row's ``depends_on`` names a job in one of ``statuses`` (a correlated EXISTS)."""
    dependency = aliased(Job)
    return exists().where(dependency.id == Job.depends_on, dependency.status.in_(list(statuses)))


def _may_run() -> ColumnElement[bool]:
    """No dependency, or one that succeeded."""
    return or_(Job.depends_on.is_(None), _dependency_in(("succeeded",)))


def _not_waiting() -> ColumnElement[bool]:
    """No dependency, or one that ended (a claim then runs or fails the job)."""
    return or_(Job.depends_on.is_(None), _dependency_in(TERMINAL_STATUSES))


def fail_dependents(session: Session, job_id: str, *, now: datetime | None = None) -> list[str]:
    """Fail the queued jobs waiting for ``job_id`` (which failed or was cancelled), and theirs
    in turn, each saying which job it waited for and how that ended; their ids."""
    now = now if now is not None else utc_now()
    failed: list[str] = []
    pending = [job_id]
    while pending:
        ended = session.execute(
            select(Job.id, Job.kind, Job.status, Job.error).where(Job.id == pending.pop())
        ).one_or_none()
        if ended is None or ended.status not in ("failed", "cancelled"):
            continue
        message = f"the {ended.kind} job {ended.id} it waited for {ended.status}"
        if ended.error:
            message += f": {ended.error}"
        waiting = session.scalars(
            select(Job.id).where(Job.depends_on == ended.id, Job.status == "queued")
        ).all()
        for dependent in waiting:
            result = session.execute(
                update(Job)
                .where(Job.id == dependent, Job.status == "queued")
                .values(status="failed", error=message, finished_at=now)
                .execution_options(synchronize_session=False)
            )
            if _rowcount(result) == 1:
                failed.append(dependent)
                pending.append(dependent)
    return failed


def ready_dependents(db: Database, job_id: str) -> list[str]:
    """The queued jobs that waited for ``job_id`` and may now run (it succeeded): enqueue them."""
    with db.read_session() as session:
        return list(
            session.scalars(
                select(Job.id).where(
                    Job.depends_on == job_id,
                    Job.status == "queued",
                    Job.cancel_requested.is_(False),
                    _may_run(),
                )
            ).all()
        )


def _claimable() -> ColumnElement[bool]:
    return and_(
        Job.status == "queued",
        Job.cancel_requested.is_(False),
        Job.attempts < Job.max_attempts,
        _may_run(),
    )


def fairer_job(session: Session, job_id: str) -> str | None:
    """A job to run instead of ``job_id``, for fairness across teams: if the team of
    ``job_id`` (claimable) already runs jobs, the oldest claimable job of the team that runs
    the fewest, provided that is fewer; None if ``job_id`` is as fair as any.

    So one team's many queued jobs (or its long ones) do not hold every worker while another
    team waits: each time a worker frees up, the least served team's oldest job goes first.
    """
    row = session.execute(select(Job.team_id).where(Job.id == job_id, _claimable())).one_or_none()
    if row is None:
        return None
    running = (
        select(Job.team_id, func.count().label("n"))
        .where(Job.status == "running")
        .group_by(Job.team_id)
        .subquery()
    )
    mine = session.scalar(select(running.c.n).where(running.c.team_id == row.team_id)) or 0
    if mine == 0:
        return None  # no team runs fewer
    load = func.coalesce(running.c.n, 0)
    return session.scalar(
        select(Job.id)
        .outerjoin(running, running.c.team_id == Job.team_id)
        .where(_claimable(), load < mine)
        .order_by(load, Job.created_at, Job.id)
        .limit(1)
    )


def claim(db: Database, job_id: str, worker: str, *, fair: bool = False) -> Claim | None:
    """Claim a queued job whose dependency (if any) succeeded; None if another worker won, the
    job is no longer queued, or it still waits (its dependency's end enqueues it again). A job
    whose dependency failed or was cancelled is failed here, saying so.

    With ``fair``, the claim may be of another job (:func:`fairer_job`): the returned
    ``Claim.job_id`` says which, and ``job_id`` stays queued (the caller enqueues it again).
    """
    lease = str(uuid.uuid4())
    now = utc_now()
    with db.write() as session:
        named = job_id
        # The fairer job first; if another worker took it meanwhile, the job named.
        candidates = [found] if fair and (found := fairer_job(session, named)) else []
        for job_id in [*candidates, named]:  # the one claimed is used below
            result = session.execute(
                update(Job)
                .where(Job.id == job_id, _claimable())
                .values(
                    status="running",
                    lease=lease,
                    worker=worker[:128],
                    attempts=Job.attempts + 1,
                    heartbeat_at=now,
                    started_at=func.coalesce(Job.started_at, now),
                )
                .execution_options(synchronize_session=False)
            )
            if _rowcount(result) == 1:
                break
        if _rowcount(result) != 1:
            dependency = session.scalar(
                select(Job.depends_on).where(
                    Job.id == job_id,
                    Job.status == "queued",
                    _dependency_in(("failed", "cancelled")),
                )
            )
            if dependency is not None:  # it ended while this job was being submitted
                fail_dependents(session, dependency, now=now)
            return None
        job = session.scalars(select(Job).where(Job.id == job_id)).one()
        return Claim(
            job_id=job.id,
            team_id=job.team_id,
            kind=job.kind,
            params=dict(job.params),
            attempt=job.attempts,
            lease=lease,
        )


def _held(job_id: str, lease: str) -> ColumnElement[bool]:
    return and_(Job.id == job_id, Job.lease == lease, Job.status == "running")


def heartbeat(
    db: Database, job_id: str, lease: str, progress: dict[str, Any] | None = None
) -> Literal["ok", "cancelled", "lost"]:
    """Refresh the heartbeat (and progress, if given); says whether to go on."""
    values: dict[str, Any] = {"heartbeat_at": utc_now()}
    if progress is not None:
        values["progress"] = progress
    with db.write() as session:
        result = session.execute(
            update(Job)
            .where(_held(job_id, lease))
            .values(**values)
            .execution_options(synchronize_session=False)
        )
        if _rowcount(result) != 1:
            return "lost"
        cancel = session.scalar(select(Job.cancel_requested).where(Job.id == job_id))
    return "cancelled" if cancel else "ok"


def finish(
    db: Database, job_id: str, lease: str, commit: Commit, progress: dict[str, Any] | None = None
) -> bool:
    """Mark succeeded (with ``progress``, if given) and run ``commit`` in one transaction;
    False (nothing written) if the lease was lost or a cancel was requested meanwhile."""
    values: dict[str, Any] = {
        "status": "succeeded",
        "finished_at": utc_now(),
        "heartbeat_at": utc_now(),
        "error": None,
    }
    if progress is not None:
        values["progress"] = progress
    with db.write() as session:
        result = session.execute(
            update(Job)
            .where(_held(job_id, lease), Job.cancel_requested.is_(False))
            .values(**values)
            .execution_options(synchronize_session=False)
        )
        if _rowcount(result) != 1:
            session.rollback()
            return False
        outcome = commit(session)
        session.execute(
            update(Job)
            .where(Job.id == job_id)
            .values(result=outcome)
            .execution_options(synchronize_session=False)
        )
    return True


def end(
    db: Database,
    job_id: str,
    lease: str,
    status: Literal["failed", "cancelled"],
    error: str | None = None,
) -> bool:
    """Fail or cancel a job this worker holds, and the jobs waiting for it."""
    with db.write() as session:
        result = session.execute(
            update(Job)
            .where(_held(job_id, lease))
            .values(status=status, error=error, finished_at=utc_now())
            .execution_options(synchronize_session=False)
        )
        if _rowcount(result) != 1:
            return False
        fail_dependents(session, job_id)
        return True


def fail_queued(db: Database, job_id: str, error: str) -> bool:
    """``queued`` -> ``failed`` with ``error`` (a job that could not be enqueued)."""
    with db.write() as session:
        result = session.execute(
            update(Job)
            .where(Job.id == job_id, Job.status == "queued")
            .values(status="failed", error=error, finished_at=utc_now())
            .execution_options(synchronize_session=False)
        )
        return _rowcount(result) == 1


def cancel_requested(db: Database, job_id: str) -> bool:
    with db.read_session() as session:
        return bool(session.scalar(select(Job.cancel_requested).where(Job.id == job_id)))


def request_cancel(session: Session, job: Job) -> Job:
    """Cancel now if queued; ask the worker to stop if running; terminal jobs are unchanged."""
    now = utc_now()
    if job.status == "queued":
        session.execute(
            update(Job)
            .where(Job.id == job.id, Job.status == "queued")
            .values(status="cancelled", cancel_requested=True, finished_at=now)
            .execution_options(synchronize_session=False)
        )
    if job.status in ("queued", "running"):
        session.execute(
            update(Job)
            .where(Job.id == job.id, Job.status.in_(("queued", "running")))
            .values(cancel_requested=True)
            .execution_options(synchronize_session=False)
        )
    if job.status == "queued":
        fail_dependents(session, job.id, now=now)
    session.flush()
    session.refresh(job)
    return job


def reap(
    db: Database,
    *,
    stale_seconds: float,
    requeue_seconds: float,
    now: datetime | None = None,
    queue_pending: int | None = None,
) -> list[str]:
    """Recover jobs whose worker is gone; the ids returned must be enqueued (again).

    ``queue_pending`` (messages waiting in the queue, if known): queued jobs are enqueued again
    only when the queue holds fewer messages than there are queued jobs, i.e. when some message
    really is missing, not merely waiting behind a backlog.
    """
    now = now if now is not None else utc_now()
    stale_before = now - timedelta(seconds=stale_seconds)
    requeue_before = now - timedelta(seconds=requeue_seconds)
    to_enqueue: list[str] = []
    with db.write() as session:
        stale = session.execute(
            select(Job.id, Job.lease, Job.attempts, Job.max_attempts, Job.cancel_requested).where(
                Job.status == "running", Job.heartbeat_at < stale_before
            )
        ).all()
        for job_id, lease, attempts, max_attempts, cancel in stale:
            # Re-checked under the UPDATE: a heartbeat that committed since the SELECT wins.
            held = and_(
                Job.id == job_id,
                Job.lease == lease,
                Job.status == "running",
                Job.heartbeat_at < stale_before,
            )
            values: dict[str, Any]
            if cancel:
                values = {"status": "cancelled", "finished_at": now}
            elif attempts >= max_attempts:
                values = {
                    "status": "failed",
                    "finished_at": now,
                    "error": f"its worker was lost {attempts} times (no heartbeat for "
                    f"{stale_seconds:g} s); gave up after {max_attempts} attempts",
                }
            else:
                values = {"status": "queued", "lease": None, "worker": None, "enqueued_at": now}
            result = session.execute(
                update(Job)
                .where(held)
                .values(**values)
                .execution_options(synchronize_session=False)
            )
            if _rowcount(result) == 1 and values["status"] == "queued":
                to_enqueue.append(job_id)
            elif _rowcount(result) == 1:
                fail_dependents(session, job_id, now=now)
        # Jobs waiting for a job that has not ended have no message, and need none.
        # Queued but never claimed for a long time: its message may be lost (queue flushed,
        # the API died between commit and enqueue). A second message is harmless: one claim wins.
        waiting = or_(Job.enqueued_at.is_(None), Job.enqueued_at < requeue_before)
        if queue_pending is not None:
            queued = (
                session.scalar(
                    select(func.count())
                    .select_from(Job)
                    .where(Job.status == "queued", Job.cancel_requested.is_(False), _not_waiting())
                )
                or 0
            )
            if queue_pending >= queued:
                return to_enqueue  # every queued job still has its message
        lost = session.scalars(
            select(Job.id).where(
                Job.status == "queued", Job.cancel_requested.is_(False), waiting, _not_waiting()
            )
        ).all()
        for job_id in lost:
            # Conditional on `waiting` again, so that of two reapers only one enqueues it.
            result = session.execute(
                update(Job)
                .where(Job.id == job_id, Job.status == "queued", waiting)
                .values(enqueued_at=now)
                .execution_options(synchronize_session=False)
            )
            if _rowcount(result) == 1:
                to_enqueue.append(job_id)
    return to_enqueue


def artifacts(session: Session, job_id: str, name: str | None = None) -> list[tuple[str, str, int]]:
    """(name, media type, size in bytes) of a job's artifacts (or of the one named)."""
    query = (
        select(JobArtifact.name, JobArtifact.media_type, func.length(JobArtifact.data))
        .where(JobArtifact.job_id == job_id)
        .order_by(JobArtifact.name)
    )
    if name is not None:
        query = query.where(JobArtifact.name == name)
    return [(row[0], row[1], int(row[2] or 0)) for row in session.execute(query)]


def artifact_bytes(
    db: Database, job_id: str, name: str, size: int, chunk: int = 4 * 1024 * 1024
) -> Iterator[bytes]:
    """The artifact's bytes, ``chunk`` at a time (SQL ``substr``: never the whole blob in
    memory, on SQLite and PostgreSQL alike)."""
    for start in range(0, size, chunk):
        with db.read_session() as session:
            part = session.scalar(
                select(func.substr(JobArtifact.data, start + 1, chunk)).where(
                    JobArtifact.job_id == job_id, JobArtifact.name == name
                )
            )
        if part is None:  # deleted meanwhile
            return
        yield bytes(part)


def delete_artifacts(session: Session, job_id: str) -> tuple[int, int]:
    """Delete a job's artifacts: (how many, their bytes)."""
    found = artifacts(session, job_id)
    session.execute(
        delete(JobArtifact)
        .where(JobArtifact.job_id == job_id)
        .execution_options(synchronize_session=False)
    )
    return len(found), sum(size for _name, _type, size in found)


def delete_job(session: Session, job_id: str) -> None:
    """Delete a job row; its artifacts go with it (ON DELETE CASCADE)."""
    session.execute(
        delete(JobArtifact)
        .where(JobArtifact.job_id == job_id)
        .execution_options(synchronize_session=False)
    )
    session.execute(
        delete(Job).where(Job.id == job_id).execution_options(synchronize_session=False)
    )


def _rowcount(result: Any) -> int:
    return int(result.rowcount)
