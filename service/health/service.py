"""Readiness probes: the database and the queue storage answer."""

from __future__ import annotations

from service.db.engine import Database
from service.jobs import queue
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
