"""Runs one claimed job: heartbeat thread, progress, cancel checks, and the final commit."""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from collections.abc import Callable
from typing import Any, Literal

from sqlalchemy.exc import OperationalError

from service.db.engine import Database
from service.db.tables import iso, utc_now
from service.jobs import repository
from service.jobs.context import JobFailed, JobStopped
from service.kit import storage
from service.kit.settings import Settings
from workers import kinds

logger = logging.getLogger("workers.runner")
Outcome = Literal["succeeded", "failed", "cancelled", "lost", "skipped"]
PROGRESS_INTERVAL = 0.25  # s between progress writes (the last one is always written)
STORAGE_RETRY_SECONDS = 1.0  # between tries to store a result while the storage is full


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}:{threading.current_thread().name}"


class RunningJob:
    """The :class:`~service.jobs.context.JobContext` of a job this worker holds."""

    def __init__(self, db: Database, settings: Settings, claim: repository.Claim) -> None:
        self.db = db
        self.settings = settings
        self.job_id = claim.job_id
        self.team_id = claim.team_id
        self.kind = claim.kind
        self.params = claim.params
        self.attempt = claim.attempt
        self.lease = claim.lease
        self._stopped: Literal["cancelled", "lost"] | None = None
        self._lock = threading.Lock()
        self._pending: dict[str, Any] | None = None
        self.last_progress: dict[str, Any] | None = None  # what the client saw last
        self._last_write = 0.0
        self._done = threading.Event()
        self._beater = threading.Thread(
            target=self._beat, name=f"heartbeat-{self.job_id[:8]}", daemon=True
        )

    # -- JobContext ------------------------------------------------------------------------
    def check(self) -> None:
        if self._stopped is not None:
            raise JobStopped(self._stopped)

    def progress(self, **fields: Any) -> None:
        self.check()
        now = time.monotonic()
        with self._lock:
            self._pending = fields
            due = now - self._last_write >= PROGRESS_INTERVAL
        if due:
            self._write()
        self.check()

    # -- heartbeat ---------------------------------------------------------------------------
    def _write(self) -> None:
        with self._lock:
            pending, self._pending = self._pending, None
            self._last_write = time.monotonic()
        try:
            state = repository.heartbeat(self.db, self.job_id, self.lease, pending)
        except Exception as error:  # a database hiccup: try again at the next beat
            reason = storage.storage_fault(error)
            if reason is not None:
                logger.warning("heartbeat of job %s not written: %s", self.job_id, reason)
            else:
                logger.exception("heartbeat of job %s failed", self.job_id)
            with self._lock:
                if self._pending is None:
                    self._pending = pending
            return
        if pending is not None:
            self.last_progress = pending
        if state != "ok":
            self._stopped = state

    def _beat(self) -> None:
        while not self._done.wait(self.settings.job_heartbeat_seconds):
            self._write()

    def start(self) -> None:
        self._beater.start()

    def stop(self) -> None:
        self._done.set()
        self._beater.join(timeout=5.0)
        # The last progress, unless the heartbeat thread is still stuck in a write (a busy
        # database): the finish must not wait behind it.
        if self._pending is not None and self._stopped is None and not self._beater.is_alive():
            self._write()


def execute(
    db: Database,
    settings: Settings,
    job_id: str,
    worker: str | None = None,
    enqueue: Callable[[str], None] | None = None,
) -> Outcome:
    """Claim ``job_id`` and run it to an end; ``skipped`` if another worker holds it, it is no
    longer queued (a duplicate message) or it waits for another job. Once it succeeded, the
    jobs that waited for it are put on the queue with ``enqueue`` (else the reaper finds them)."""
    try:
        claim = repository.claim(db, job_id, worker or worker_name(), fair=settings.job_fair_claim)
    except OperationalError as error:
        reason = storage.storage_fault(error)
        if reason is None:
            raise
        # Nothing was written: the job stays queued and a reaper enqueues it again later.
        logger.error("job %s not started: %s (it stays queued)", job_id, reason)
        return "skipped"
    if claim is None:
        return "skipped"
    if claim.job_id != job_id:
        # A fairer job was claimed instead (another team's: repository.fairer_job); the one
        # this message named stays queued and goes back on the queue (else a reaper's).
        logger.info("job %s waits: job %s of a less served team goes first", job_id, claim.job_id)
        if enqueue is not None:
            try:
                enqueue(job_id)
            except Exception:
                logger.exception("could not enqueue job %s again; a reaper will", job_id)
        job_id = claim.job_id
    job = RunningJob(db, settings, claim)
    logger.info("job %s (%s) attempt %d started", job_id, claim.kind, claim.attempt)
    job.start()
    try:
        try:
            commit = kinds.handler(claim.kind)(job)
            job.check()
        finally:
            job.stop()
        finished = _finish(db, settings, job, commit)
        if finished is None:
            return "lost"
        if finished:
            logger.info("job %s succeeded", job_id)
            _release_dependents(db, job_id, enqueue)
            return "succeeded"
        return _after_stop(db, job)
    except JobStopped:
        return _after_stop(db, job)
    except StorageStayedFull as error:
        return _fail_for_storage(db, job, str(error))
    except (JobFailed, ValueError) as error:
        repository.end(db, job_id, claim.lease, "failed", str(error))
        logger.info("job %s failed: %s", job_id, error)
        return "failed"
    except Exception as error:
        logger.exception("job %s crashed", job_id)
        repository.end(
            db, job_id, claim.lease, "failed", f"internal error ({type(error).__name__}): {error}"
        )
        return "failed"


FINISH_RETRIES = 4


def _release_dependents(db: Database, job_id: str, enqueue: Callable[[str], None] | None) -> None:
    if enqueue is None:
        return
    try:
        for dependent in repository.ready_dependents(db, job_id):
            enqueue(dependent)
    except Exception:  # the reaper enqueues them later
        logger.exception("could not enqueue the jobs waiting for job %s", job_id)


class StorageStayedFull(Exception):
    """The result could not be stored within ``job_storage_wait_seconds``: the message says
    why (it becomes the job's error)."""


def _finish(db: Database, settings: Settings, job: RunningJob, commit: Any) -> bool | None:
    """repository.finish, retried when the database is momentarily unavailable (locked,
    connection dropped); None if it stays so: the job is left `running` without heartbeat, so
    the reaper gives it another attempt instead of failing work that was done. A full storage
    is not momentary: the job waits for space (:func:`_wait_for_storage`)."""
    for attempt in range(FINISH_RETRIES):
        try:
            return repository.finish(db, job.job_id, job.lease, commit, progress=job.last_progress)
        except OperationalError as error:
            reason = storage.storage_fault(error)
            if reason is not None:
                return _wait_for_storage(db, settings, job, commit, reason)
            logger.warning(
                "finishing job %s: database unavailable (try %d of %d)",
                job.job_id,
                attempt + 1,
                FINISH_RETRIES,
                exc_info=True,
            )
            time.sleep(0.5 * 2**attempt)
    return None


def _wait_for_storage(
    db: Database, settings: Settings, job: RunningJob, commit: Any, reason: str
) -> bool:
    """Keep the result and try to store it every second until space is back (the job stays
    `running`, its heartbeat kept and its progress saying so, where the database still takes
    such a small write); StorageStayedFull after ``job_storage_wait_seconds``."""
    wait = settings.job_storage_wait_seconds
    started = utc_now()
    deadline = time.monotonic() + wait
    logger.error(
        "job %s: its result cannot be stored: %s; waiting up to %g s for space "
        "(the job stays running)",
        job.job_id,
        reason,
        wait,
    )
    storage.faults.record(reason)
    waiting = {
        "stage": "waiting_for_storage",
        "reason": f"the result is kept in the worker and stored when space is back: {reason}",
        "since": iso(started),
        "fraction": (job.last_progress or {}).get("fraction", 1.0),
    }
    while True:
        try:
            state = repository.heartbeat(db, job.job_id, job.lease, waiting)
        except OperationalError:
            state = "ok"  # not even that fits: the worker's log and readiness show it
        if state != "ok":
            return False  # cancelled or reaped meanwhile: _after_stop decides
        if time.monotonic() >= deadline:
            raise StorageStayedFull(
                f"the result could not be stored: the storage stayed full for {wait:g} s "
                f"({reason}); nothing was stored. Free space, then submit the job again"
            )
        time.sleep(min(STORAGE_RETRY_SECONDS, max(0.0, deadline - time.monotonic())))
        try:  # the progress the client saw before the wait (not "waiting") with the result
            finished = repository.finish(
                db, job.job_id, job.lease, commit, progress=job.last_progress or {"fraction": 1.0}
            )
        except OperationalError as error:
            if storage.storage_fault(error) is None:
                logger.warning("storing job %s: database unavailable", job.job_id, exc_info=True)
            continue
        logger.info("job %s: space is back, its result is stored", job.job_id)
        return finished


def _fail_for_storage(db: Database, job: RunningJob, message: str) -> Outcome:
    try:
        ended = repository.end(db, job.job_id, job.lease, "failed", message)
    except OperationalError as error:
        logger.error(
            "job %s: %s; its failure could not be recorded either (%s): it stays "
            "running until a reaper takes it",
            job.job_id,
            message,
            storage.storage_fault(error) or error,
        )
        return "lost"
    logger.error("job %s failed: %s", job.job_id, message)
    return "failed" if ended else _after_stop(db, job)


def _after_stop(db: Database, job: RunningJob) -> Outcome:
    """The handler stopped, or finish() refused: a requested cancel ends the job (if this
    worker still holds it); otherwise the lease went to another attempt."""
    if repository.cancel_requested(db, job.job_id) and repository.end(
        db, job.job_id, job.lease, "cancelled"
    ):
        logger.info("job %s cancelled", job.job_id)
        return "cancelled"
    logger.warning(
        "job %s: lease lost (reaped after a stale heartbeat); result dropped", job.job_id
    )
    return "lost"
