"""Readiness probes: the database and the queue storage answer, and the storage has room."""

from __future__ import annotations

from pathlib import Path

from service.db.engine import Database
from service.jobs import queue
from service.kit import storage
from service.kit.settings import Settings


def check_database(db: Database) -> str:
    try:
        db.ping()
    except Exception as error:  # any driver error means "not ready"
        return f"unreachable: {type(error).__name__}"
    return "ok"


def check_queue(settings: Settings) -> str:
    """Reach the queue storage the workers use (service.jobs.queue, as they do)."""
    try:
        queue.ping(settings)
    except ValueError:
        return "unsupported queue URL"
    except Exception as error:  # any client error means "not ready"
        return f"unreachable: {type(error).__name__}"
    return "ok"


def local_files(settings: Settings, db: Database) -> list[Path]:
    """The files this process writes on its own filesystems: the SQLite database, the SQLite
    queue and the data directory if there is one (PostgreSQL and Redis keep theirs
    elsewhere)."""
    paths = [settings.data_dir] if settings.data_dir.exists() else []
    database = db.engine.url.database
    if db.is_sqlite and database and database != ":memory:":
        paths.append(Path(database))
    queue_file = queue.sqlite_path(settings)
    if queue_file is not None:
        paths.append(queue_file)
    return paths


def _mib(n_bytes: int) -> str:
    return f"{n_bytes / 1024**2:.1f} MiB"


def check_storage(settings: Settings, db: Database) -> str:
    """``ok``, or ``full: …`` if a local filesystem of the service has less than
    ``min_free_bytes`` free, or if this process saw a write refused for a full storage in the
    last ``storage_fault_seconds`` (how a full PostgreSQL or Redis shows)."""
    for path in local_files(settings, db):
        free = storage.free_bytes(path)
        if free is not None and free < settings.min_free_bytes:
            return (
                f"full: {_mib(free)} free on the filesystem of {path} (less than "
                f"CDPR_MIN_FREE_BYTES, {_mib(settings.min_free_bytes)})"
            )
    recent = storage.faults.recent(settings.storage_fault_seconds)
    if recent is not None:
        reason, age = recent
        return f"full: a write was refused {age:.0f} s ago: {reason}"
    return "ok"
