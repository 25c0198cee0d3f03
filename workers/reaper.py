"""Finds jobs whose worker is gone and puts them back on the queue (or ends them).

Every worker process runs one reaper thread; several reapers are safe together because each
recovery is a conditional UPDATE that only one of them can win.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from service.db.engine import Database
from service.jobs import repository
from service.kit import storage
from service.kit.settings import Settings

logger = logging.getLogger("workers.reaper")


def reap_once(
    db: Database,
    settings: Settings,
    enqueue: Callable[[str], None],
    pending: Callable[[], int] | None = None,
) -> list[str]:
    """One pass; ``pending()`` counts the messages waiting in the queue (None: unknown)."""
    waiting = None
    if pending is not None:
        try:
            waiting = int(pending())
        except Exception:  # the queue is unreachable: assume messages may be missing
            logger.exception("could not count the queue's messages")
    ids = repository.reap(
        db,
        stale_seconds=settings.job_stale_seconds,
        requeue_seconds=settings.job_requeue_seconds,
        queue_pending=waiting,
    )
    enqueued, failed = [], []
    reason = None
    for job_id in ids:
        try:
            enqueue(job_id)
            enqueued.append(job_id)
        except Exception as error:  # the queue is down; the job stays queued, retried later
            failed.append(job_id)
            reason = storage.storage_fault(error) or f"{type(error).__name__}: {error}"
    if failed:
        logger.error(
            "reaper could not enqueue %d job(s) (%s): %s; they stay queued and are "
            "retried after CDPR_JOB_REQUEUE_SECONDS",
            len(failed),
            reason,
            ", ".join(failed),
        )
    if enqueued:
        logger.info("reaper enqueued %d job(s): %s", len(enqueued), ", ".join(enqueued))
    return enqueued


class Reaper:
    def __init__(
        self,
        db: Database,
        settings: Settings,
        enqueue: Callable[[str], None],
        pending: Callable[[], int] | None = None,
    ) -> None:
        self.db, self.settings, self.enqueue, self.pending = db, settings, enqueue, pending
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="reaper", daemon=True)

    def _run(self) -> None:
        while True:
            try:
                reap_once(self.db, self.settings, self.enqueue, self.pending)
            except Exception as error:
                reason = storage.storage_fault(error)
                if reason is not None:
                    logger.error("reaper pass not written: %s", reason)
                else:
                    logger.exception("reaper pass failed")
            if self._stop.wait(self.settings.reaper_interval_seconds):
                return

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
