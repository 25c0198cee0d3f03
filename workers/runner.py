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
from service.jobs import repository
from service.jobs.context import JobFailed, JobStopped
from service.kit.settings import Settings
from workers import kinds

logger = logging.getLogger("workers.runner")
Outcome = Literal["succeeded", "failed", "cancelled", "lost", "skipped"]
PROGRESS_INTERVAL = 0.25  # s between progress writes (the last one is always written)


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
        self._last_write = 0.0
        self._done = threading.Event()
        self._beater = threading.Thread(target=self._beat, name=f"heartbeat-{self.job_id[:8]}",
                                        daemon=True)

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
        except Exception:  # a database hiccup: try again at the next beat
            logger.exception("heartbeat of job %s failed", self.job_id)
            with self._lock:
                if self._pending is None:
                    self._pending = pending
            return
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


def execute(db: Database, settings: Settings, job_id: str, worker: str | None = None,
            enqueue: Callable[[str], None] | None = None) -> Outcome:
    """Claim ``job_id`` and run it to an end; ``skipped`` if another worker holds it, it is no
    longer queued (a duplicate message) or it waits for another job. Once it succeeded, the
    jobs that waited for it are put on the queue with ``enqueue`` (else the reaper finds them)."""
    claim = repository.claim(db, job_id, worker or worker_name())
    if claim is None:
        return "skipped"
    job = RunningJob(db, settings, claim)
    logger.info("job %s (%s) attempt %d started", job_id, claim.kind, claim.attempt)
    job.start()
    try:
        try:
            commit = kinds.handler(claim.kind)(job)
            job.check()
        finally:
            job.stop()
        finished = _finish(db, job_id, claim.lease, commit)
        if finished is None:
            return "lost"
        if finished:
            logger.info("job %s succeeded", job_id)
            _release_dependents(db, job_id, enqueue)
            return "succeeded"
        return _after_stop(db, job)
    except JobStopped:
        return _after_stop(db, job)
    except (JobFailed, ValueError) as error:
        repository.end(db, job_id, claim.lease, "failed", str(error))
        logger.info("job %s failed: %s", job_id, error)
        return "failed"
    except Exception as error:
        logger.exception("job %s crashed", job_id)
        repository.end(db, job_id, claim.lease, "failed",
                       f"internal error ({type(error).__name__}): {error}")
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


def _finish(db: Database, job_id: str, lease: str, commit: Any) -> bool | None:
    """repository.finish, retried when the database is momentarily unavailable (locked,
    connection dropped); None if it stays so: the job is left `running` without heartbeat, so
    the reaper gives it another attempt instead of failing work that was done."""
    for attempt in range(FINISH_RETRIES):
        try:
            return repository.finish(db, job_id, lease, commit)
        except OperationalError:
            logger.warning("finishing job %s: database unavailable (try %d of %d)", job_id,
                           attempt + 1, FINISH_RETRIES, exc_info=True)
            time.sleep(0.5 * 2**attempt)
    return None


def _after_stop(db: Database, job: RunningJob) -> Outcome:
    """The handler stopped, or finish() refused: a requested cancel ends the job (if this
    worker still holds it); otherwise the lease went to another attempt."""
    if (repository.cancel_requested(db, job.job_id)
            and repository.end(db, job.job_id, job.lease, "cancelled")):
        logger.info("job %s cancelled", job.job_id)
        return "cancelled"
    logger.warning("job %s: lease lost (reaped after a stale heartbeat); result dropped",
                   job.job_id)
    return "lost"
