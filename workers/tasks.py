"""The worker's side of the queue: run the one huey task (a job by id) with the runner, and the
huey consumer that takes its messages. Everything else lives in the jobs table.

The task's name and storage come from :mod:`service.jobs.queue`, which the API enqueues with,
so the two agree without sharing an instance.
"""

from __future__ import annotations

import threading
from typing import Any

from huey import Huey
from huey.consumer import Consumer

from service.db.engine import Database
from service.jobs import queue
from service.kit.settings import Settings
from workers import runner

_lock = threading.Lock()
_databases: dict[str, Database] = {}


def _database(settings: Settings) -> Database:
    url = settings.resolved_database_url
    with _lock:
        if url not in _databases:
            _databases[url] = Database.from_settings(settings)
        return _databases[url]


def bind(huey: Huey, settings: Settings, database: Database | None = None) -> Any:
    """Make ``huey``'s task run jobs in this process (idempotent per instance); the task."""

    def run(job_id: str) -> None:
        runner.execute(
            database if database is not None else _database(settings),
            settings,
            job_id,
            enqueue=lambda dependent: task(dependent),
        )

    task = queue.job_task(huey, run)
    return task


def create_consumer(huey: Huey, *, threads: int = 2) -> Consumer:
    """A consumer with ``threads`` worker threads; ``run()`` blocks until SIGINT/SIGTERM."""
    # An idle consumer polls the queue with exponential backoff; capped at 0.5 s (huey's default
    # is 10 s), so a job submitted to an idle worker starts within half a second. A poll is one
    # cheap query (Redis blocks instead of polling).
    return huey.create_consumer(
        workers=threads,
        worker_type="thread",
        periodic=True,
        check_worker_health=True,
        initial_delay=0.05,
        backoff=1.15,
        max_delay=0.5,
    )
