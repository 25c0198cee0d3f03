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
from service.kit.settings import Settings

logger = logging.getLogger("workers.reaper")


def reap_once(db: Database, settings: Settings, enqueue: Callable[[str], None],
              pending: Callable[[], int] | None = None) -> list[str]:
    """One pass; ``pending()`` counts the messages waiting in the queue (None: unknown)."""
    waiting = None
    if pending is not None:
        try:
            waiting = int(pending())
        except Exception:  # the queue is unreachable: assume messages may be missing
            logger.exception("could not count the queue's messages")
    ids = repository.reap(db, stale_seconds=settings.job_stale_seconds,
                          requeue_seconds=settings.job_requeue_seconds, queue_pending=waiting)
    for job_id in ids:
        try:
            enqueue(job_id)
        except Exception:  # the queue is down; the job stays queued and is retried later
            logger.exception("could not enqueue recovered job %s", job_id)
    if ids:
        logger.info("reaper enqueued %d job(s): %s", len(ids), ", ".join(ids))
    return ids


class Reaper:
    def __init__(self, db: Database, settings: Settings, enqueue: Callable[[str], None],
                 pending: Callable[[], int] | None = None) -> None:
        self.db, self.settings, self.enqueue, self.pending = db, settings, enqueue, pending
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="reaper", daemon=True)

    def _run(self) -> None:
        while True:
            try:
                reap_once(self.db, self.settings, self.enqueue, self.pending)
            except Exception:
                logger.exception("reaper pass failed")
            if self._stop.wait(self.settings.reaper_interval_seconds):
                return

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
