"""The job queue: the huey storage chosen by settings alone, and the one task on it.

- ``CDPR_QUEUE_URL`` unset (embedded default): SqliteHuey in ``<CDPR_DATA_DIR>/queue.sqlite3``;
- ``redis://…``, ``rediss://…`` or ``unix://…``: RedisHuey, keys prefixed by ``CDPR_QUEUE_NAME``;
- ``sqlite:///path``: SqliteHuey in that file;
- ``postgresql://…`` (or ``postgresql+psycopg://…``): PostgresHuey, i.e. huey's ``SqlHuey``
  (peewee, psycopg 3) storing its tables (``task``, ``schedule``, ``kv``, ``counter``) in that
  database, rows keyed by ``CDPR_QUEUE_NAME``. Use a database of its own (huey's table names
  are generic), e.g. ``…/cdpr_queue``; dequeue uses ``FOR UPDATE SKIP LOCKED``.

The queue carries job ids only (the jobs table is the source of truth), as messages of one task
named :data:`TASK_NAME`. The API enqueues them (:func:`make_enqueue`); a worker registers what
runs them (``workers.tasks.bind``); readiness probes the same storage (:func:`ping`). Nothing is
built at import time.
"""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from huey import Huey, RedisHuey, SqliteHuey

from service.kit import storage
from service.kit.settings import Settings

TASK_NAME = "cdpr.run_job"
REDIS_SCHEMES = ("redis://", "rediss://", "unix://")
POSTGRES_SCHEMES = ("postgresql://", "postgresql+psycopg://", "postgres://")
SQLITE_SCHEME = "sqlite:///"
Enqueue = Callable[[str], None]
RunJob = Callable[[str], None]


def _unsupported(url: str) -> ValueError:
    return ValueError(
        "`CDPR_QUEUE_URL` must start with redis://, rediss://, unix://, sqlite:/// "
        f"or postgresql://, got {url!r}"
    )


def sqlite_path(settings: Settings) -> Path | None:
    """The SqliteHuey file of these settings (None: the queue is not SQLite)."""
    url = settings.queue_url
    if url is None:
        return settings.queue_sqlite_path
    if url.startswith(SQLITE_SCHEME):
        return Path(url.removeprefix(SQLITE_SCHEME))
    return None


def private_queue_file(settings: Settings, path: Path) -> None:
    """The SqliteHuey file 0600 (its -wal and -shm follow it) in a 0700 directory: the data
    directory (tightened) for the embedded default, else one created here if missing."""
    storage.private_dir(path.parent, tighten=settings.queue_url is None)
    storage.private_file(path)


def build_huey(settings: Settings) -> Huey:
    url = settings.queue_url
    path = sqlite_path(settings)
    if path is not None:
        private_queue_file(settings, path)
        return SqliteHuey(name=settings.queue_name, filename=str(path))
    assert url is not None
    if url.startswith(REDIS_SCHEMES):
        return RedisHuey(name=settings.queue_name, url=url)
    if url.startswith(POSTGRES_SCHEMES):
        from huey.contrib.sql_huey import SqlHuey

        return SqlHuey(name=settings.queue_name, database=postgres_database(url))
    raise _unsupported(url)


def postgres_database(url: str) -> Any:
    """A peewee PostgreSQL database (psycopg 3) for a SQLAlchemy-style URL."""
    from peewee import PostgresqlDatabase
    from sqlalchemy.engine import make_url

    parsed = make_url(url)
    options: dict[str, Any] = {
        key: value
        for key, value in {
            "host": parsed.host,
            "port": parsed.port,
            "user": parsed.username,
            "password": parsed.password,
        }.items()
        if value is not None
    }
    options.update(parsed.query)
    return PostgresqlDatabase(parsed.database or "postgres", **options)


def ping(settings: Settings, *, timeout: float = 2.0) -> None:
    """Reach the queue's storage once (a readiness probe); raises if it does not answer, and
    ValueError for a URL :func:`build_huey` does not take."""
    url = settings.queue_url
    path = sqlite_path(settings)
    if path is not None:
        private_queue_file(settings, path)
        connection = sqlite3.connect(path, timeout=timeout)
        try:
            connection.execute("SELECT 1")
        finally:
            connection.close()
        return
    assert url is not None
    if url.startswith(REDIS_SCHEMES):
        import redis

        client = redis.Redis.from_url(url, socket_timeout=timeout, socket_connect_timeout=timeout)
        try:
            client.ping()
        finally:
            client.close()
    elif url.startswith(POSTGRES_SCHEMES):
        database = postgres_database(url)
        try:
            database.execute_sql("SELECT 1")
        finally:
            database.close()
    else:
        raise _unsupported(url)


def _only_enqueues(job_id: str) -> None:
    raise RuntimeError(
        f"job {job_id}: this process only enqueues jobs (`cdpr-sag worker` runs them)"
    )


_lock = threading.Lock()


def job_task(huey: Huey, run: RunJob | None = None) -> Any:
    """The task :data:`TASK_NAME` on ``huey`` (registered on first use), calling it enqueues a
    job id. A worker passes ``run``, what executes a job by id; without it (the API) the task
    only makes messages, which whichever worker consumes them runs with its own ``run``."""
    with _lock:
        task = getattr(huey, "_cdpr_run_job", None)
        if task is None:

            def run_job(job_id: str) -> None:
                # Returns None: huey stores no result (the jobs table has it), one write less.
                huey._cdpr_runner(job_id)

            huey._cdpr_runner = _only_enqueues
            task = huey.task(name=TASK_NAME, retries=0)(run_job)
            huey._cdpr_run_job = task
        if run is not None:
            huey._cdpr_runner = run
    return task


def make_enqueue(settings: Settings, huey: Huey | None = None) -> Enqueue:
    """A function that puts a job id on the queue of ``settings`` (built on first use)."""
    state: dict[str, Any] = {}
    building = threading.Lock()

    def enqueue(job_id: str) -> None:
        with building:
            if "task" not in state:
                state["task"] = job_task(huey if huey is not None else build_huey(settings))
        state["task"](job_id)

    return enqueue
