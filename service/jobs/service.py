"""Submitting jobs, reading and cancelling them (the HTTP side of the jobs table)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from sqlalchemy.orm import Session

from service.db.engine import Database
from service.db.tables import Job, iso
from service.jobs import repository
from service.jobs.params import JobParams
from service.jobs.queue import Enqueue
from service.jobs.schemas import JOB_ID_LENGTH
from service.kit import storage
from service.kit.errors import Conflict, InvalidInput, NotFound, ServiceError, StorageFull
from service.kit.security import Principal
from service.kit.settings import Settings

logger = logging.getLogger("service.jobs")
Prepare = Callable[[Session, Job], None]


def submit(
    db: Database,
    settings: Settings,
    enqueue: Enqueue,
    principal: Principal,
    *,
    kind: str,
    params: JobParams,
    prepare: Prepare | None = None,
    depends_on: str | None = None,
    estimated_seconds: float | None = None,
) -> Job:
    """Store a ``queued`` job (and whatever ``prepare`` adds in the same transaction, e.g. the
    dataset row it will fill), then enqueue its id. With ``depends_on`` (a job id) it runs only
    once that job succeeded, and fails if that job fails or is cancelled.

    If the queue is unreachable the job is still stored: a worker's reaper enqueues jobs that
    stayed queued for ``job_requeue_seconds``, so nothing is lost.

    The team's quota on queued work is checked in the same transaction (:func:`check_quota`):
    beyond it the job is not stored and the answer is 429.

    ``params`` are the kind's typed parameters (validated when they were built).
    """
    stored = params.stored()
    with db.write() as session:
        check_quota(session, settings, principal.team_id, estimated_seconds)
        job = repository.create(
            session,
            team_id=principal.team_id,
            kind=kind,
            params=stored,
            submitted_by=principal.key_id,
            max_attempts=settings.job_max_attempts,
            depends_on=depends_on,
            estimated_seconds=estimated_seconds,
        )
        if prepare is not None:
            prepare(session, job)
    try:
        enqueue(job.id)
    except Exception as error:
        reason = storage.storage_fault(error)
        if reason is None:  # the queue is down: the reaper will enqueue it
            logger.exception("could not enqueue job %s; the reaper will retry", job.id)
            return job
        # A full queue is not a brief outage: say so now rather than leave the job queued.
        storage.faults.record(reason)
        message = (
            f"the queue's storage is full ({reason}): the job was not queued and will "
            "not run; submit it again once space has been freed"
        )
        repository.fail_queued(db, job.id, message)
        logger.error("job %s: %s", job.id, message)
        raise StorageFull(f"job {job.id} could not be queued: {message}") from None
    return job


class QuotaExceeded(ServiceError):
    """The team already has as much queued work as its quota allows (429, Retry-After)."""

    status = 429
    slug = "job-quota-exceeded"
    title = "The team's quota of queued jobs is used up"


# A team at its quota is told to try again after this many seconds (a queued job of the team
# is claimed, or cancelled, meanwhile).
QUOTA_RETRY_AFTER_SECONDS = 30


def _quota_error(setting: str, message: str, limit: float, current: float) -> QuotaExceeded:
    return QuotaExceeded(
        f"{message}; the quota is {setting} = {limit:g}. Wait for queued jobs to start (or "
        "cancel some), then submit again",
        errors=[
            {
                "loc": ["quota", setting],
                "field": setting,
                "message": message,
                "type": "quota_exceeded",
                "limit": limit,
                "current": current,
            }
        ],
        headers={"Retry-After": str(QUOTA_RETRY_AFTER_SECONDS)},
    )


def check_quota(
    session: Session, settings: Settings, team_id: str, estimated_seconds: float | None
) -> None:
    """QuotaExceeded if the team has ``job_team_max_queued`` jobs queued, or if this job's
    estimated seconds would take its queued jobs' sum beyond ``job_team_max_queued_seconds``
    (a job alone may be larger: the quota bounds what waits, not one job's size). The team's
    row is locked first (PostgreSQL), so that concurrent submissions count one after another."""
    repository.lock_team(session, team_id)
    count, seconds = repository.queued_load(session, team_id)
    if count >= settings.job_team_max_queued:
        raise _quota_error(
            "CDPR_JOB_TEAM_MAX_QUEUED",
            f"the team has {count} jobs queued",
            settings.job_team_max_queued,
            count,
        )
    extra = estimated_seconds or 0.0
    if count and seconds + extra > settings.job_team_max_queued_seconds:
        raise _quota_error(
            "CDPR_JOB_TEAM_MAX_QUEUED_SECONDS",
            f"the team's queued jobs are estimated at {seconds:.0f} s of compute and this one "
            f"at {extra:.0f} s",
            settings.job_team_max_queued_seconds,
            seconds,
        )


def get(session: Session, principal: Principal, job_id: str) -> Job:
    """The team's job ``job_id``: its full id, or a unique prefix of at least
    :data:`~service.jobs.schemas.MIN_PREFIX` characters (as the dashboard and the CLI show)."""
    wanted = job_id.lower()
    if len(wanted) == JOB_ID_LENGTH:
        job = repository.by_id(session, team_id=principal.team_id, job_id=wanted)
        if job is None:
            raise NotFound(f"no job {job_id!r} in team {principal.team_name!r}")
        return job
    found = repository.by_prefix(session, team_id=principal.team_id, prefix=wanted, limit=2)
    if not found:
        raise NotFound(
            f"no job of team {principal.team_name!r} has an id starting with "
            f"{job_id!r} (`GET /api/v1/jobs` lists them)"
        )
    if len(found) > 1:
        raise InvalidInput.at(
            ("path", "job_id"),
            f"`job_id` {job_id!r} starts the ids of "
            "several jobs; give more of the id (or all 36 characters)",
        )
    return found[0]


def cancel(session: Session, principal: Principal, job_id: str) -> Job:
    job = get(session, principal, job_id)
    if job.status in ("succeeded", "failed", "cancelled"):
        raise Conflict(f"job {job_id!r} already ended: it is {job.status}")
    job = repository.request_cancel(session, job)
    session.commit()
    return job


# The one kind whose job a client deletes itself: a dataset's or a model version's job is part
# of that resource's history (removed with it).
DELETABLE_KINDS = frozenset({"trajectory_batch"})


def delete(session: Session, principal: Principal, job_id: str) -> tuple[int, int]:
    """Delete a trajectory batch: its job row and its artifacts, (artifacts, bytes) freed. A
    queued batch never runs; a running one loses its lease, so its worker stops at its next
    check (or heartbeat) and stores nothing."""
    job = get(session, principal, job_id)
    if job.kind not in DELETABLE_KINDS:
        raise Conflict(
            f"job {job.id!r} is a {job.kind} job: only trajectory batches are deleted this way "
            "(a dataset's or a model's job belongs to that dataset or model)"
        )
    freed = repository.delete_artifacts(session, job.id)
    repository.delete_job(session, job.id)
    session.commit()
    logger.info(
        "job %s (%s, %s) deleted with %d artifact(s)", job.id, job.kind, job.status, freed[0]
    )
    return freed


def delete_artifacts(session: Session, principal: Principal, job_id: str) -> tuple[int, int]:
    """Delete an ended job's artifacts (the job stays, its result's `artifacts` emptied):
    (artifacts, bytes) freed. A queued or running job has none yet: 409."""
    job = get(session, principal, job_id)
    if job.status not in ("succeeded", "failed", "cancelled"):
        raise Conflict(
            f"job {job.id!r} is {job.status}: it stores its artifacts when it succeeds; cancel "
            "it, or delete the batch (`DELETE /api/v1/jobs/{job_id}`)"
        )
    freed = repository.delete_artifacts(session, job.id)
    if isinstance(job.result, dict) and "artifacts" in job.result:
        job.result = {**job.result, "artifacts": {}}
    session.commit()
    return freed


def to_public(job: Job, *, params: bool = True) -> dict[str, Any]:
    """The job resource; ``params=False`` (lists) leaves out what was asked, which can be a
    whole request body (a batch's explicit nodes)."""
    return {
        "id": job.id,
        "kind": job.kind,
        "status": job.status,
        "progress": job.progress,
        "error": job.error,
        "result": job.result,
        "params": job.params if params else None,
        "attempts": job.attempts,
        "max_attempts": job.max_attempts,
        "cancel_requested": job.cancel_requested,
        "submitted_by": job.submitted_by,
        "depends_on": job.depends_on,
        "created_at": iso(job.created_at),
        "started_at": iso(job.started_at),
        "heartbeat_at": iso(job.heartbeat_at),
        "finished_at": iso(job.finished_at),
    }
