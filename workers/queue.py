"""The huey instance, chosen by settings alone.

- ``CDPR_QUEUE_URL`` unset (embedded default): SqliteHuey in ``<CDPR_DATA_DIR>/queue.sqlite3``;
- ``redis://…``, ``rediss://…`` or ``unix://…``: RedisHuey, keys prefixed by ``CDPR_QUEUE_NAME``;
- ``sqlite:///path``: SqliteHuey in that file;
- ``postgresql://…`` (or ``postgresql+psycopg://…``): PostgresHuey, i.e. huey's ``SqlHuey``
  (peewee, psycopg 3) storing its tables (``task``, ``schedule``, ``kv``, ``counter``) in that
  database, rows keyed by ``CDPR_QUEUE_NAME``. Use a database of its own (huey's table names
  are generic), e.g. ``…/cdpr_queue``; dequeue uses ``FOR UPDATE SKIP LOCKED``.

The instance is built on first use, never at import time.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

from huey import Huey, RedisHuey, SqliteHuey
from huey.consumer import Consumer

from service.kit.settings import Settings


def build_huey(settings: Settings) -> Huey:
    url = settings.queue_url
    if url is None:
        return _sqlite_huey(settings.queue_name, settings.queue_sqlite_path)
    if url.startswith(("redis://", "rediss://", "unix://")):
        return RedisHuey(name=settings.queue_name, url=url)
    if url.startswith("sqlite:///"):
        return _sqlite_huey(settings.queue_name, Path(url.removeprefix("sqlite:///")))
    if url.startswith(POSTGRES_SCHEMES):
        return _postgres_huey(settings.queue_name, url)
    raise ValueError(
        "`CDPR_QUEUE_URL` must start with redis://, rediss://, unix://, sqlite:/// or "
        f"postgresql://, got {url!r}")


POSTGRES_SCHEMES = ("postgresql://", "postgresql+psycopg://", "postgres://")


def postgres_database(url: str) -> Any:
    """A peewee PostgreSQL database (psycopg 3) for a SQLAlchemy-style URL."""
    from peewee import PostgresqlDatabase
    from sqlalchemy.engine import make_url

    parsed = make_url(url)
    options: dict[str, Any] = {key: value for key, value in {
        "host": parsed.host, "port": parsed.port, "user": parsed.username,
        "password": parsed.password}.items() if value is not None}
    options.update(parsed.query)
    return PostgresqlDatabase(parsed.database or "postgres", **options)


def _postgres_huey(name: str, url: str) -> Huey:
    from huey.contrib.sql_huey import SqlHuey

    return SqlHuey(name=name, database=postgres_database(url))


def _sqlite_huey(name: str, path: Path) -> Huey:
    path.parent.mkdir(parents=True, exist_ok=True)
    return SqliteHuey(name=name, filename=str(path))


@lru_cache(maxsize=1)
def get_huey() -> Huey:
    """The process-wide instance for the environment's settings."""
    return build_huey(Settings())


def create_consumer(huey: Huey, *, threads: int = 2) -> Consumer:
    """A consumer with ``threads`` worker threads; ``run()`` blocks until SIGINT/SIGTERM."""
    # An idle consumer polls the queue with exponential backoff; capped at 0.5 s (huey's default
    # is 10 s), so a job submitted to an idle worker starts within half a second. A poll is one
    # cheap query (Redis blocks instead of polling).
    return huey.create_consumer(workers=threads, worker_type="thread", periodic=True,
                                check_worker_health=True, initial_delay=0.05, backoff=1.15,
                                max_delay=0.5)
