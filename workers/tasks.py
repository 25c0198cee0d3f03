"""The one huey task: run a job by id. Everything else lives in the jobs table.

The task is registered by name (``cdpr.run_job``) on a huey instance by :func:`bind`, so the API
(which only enqueues) and the worker (which executes) agree without sharing an instance.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from huey import Huey

from service.db.engine import Database
from service.kit.settings import Settings
from workers import runner

TASK_NAME = "cdpr.run_job"
_lock = threading.Lock()
_databases: dict[str, Database] = {}


def _database(settings: Settings) -> Database:
    url = settings.resolved_database_url
    with _lock:
        if url not in _databases:
            _databases[url] = Database.from_settings(settings)
        return _databases[url]


def bind(huey: Huey, settings: Settings, database: Database | None = None) -> Any:
    """Register ``run_job`` on ``huey`` (idempotent per instance); returns the task."""
    existing = getattr(huey, "_cdpr_run_job", None)
    if existing is not None:
        return existing

    @huey.task(name=TASK_NAME, retries=0)
    def run_job(job_id: str) -> None:
        # Returns None: huey stores no result (the jobs table has it), one write less per job.
        db = database if database is not None else _database(settings)
        runner.execute(db, settings, job_id)

    huey._cdpr_run_job = run_job
    return run_job


def make_enqueue(settings: Settings, huey: Huey | None = None) -> Callable[[str], None]:
    """A function that puts a job id on the queue of ``settings`` (built on first use)."""
    from workers.queue import build_huey

    state: dict[str, Any] = {}

    def enqueue(job_id: str) -> None:
        with _lock:
            if "task" not in state:
                state["task"] = bind(huey if huey is not None else build_huey(settings), settings)
        state["task"](job_id)

    return enqueue
