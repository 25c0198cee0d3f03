"""Readiness probes: the database and the queue storage answer."""

from __future__ import annotations

import sqlite3

import redis

from service.db.engine import Database
from service.kit.settings import Settings


def check_database(db: Database) -> str:
    try:
        db.ping()
    except Exception as error:  # any driver error means "not ready"
        return f"unreachable: {type(error).__name__}"
    return "ok"


def check_queue(settings: Settings) -> str:
    """Reach the queue storage the workers use (same URL rules as workers/queue.py)."""
    url = settings.queue_url
    try:
        if url is None:
            settings.queue_sqlite_path.parent.mkdir(parents=True, exist_ok=True)
            connection = sqlite3.connect(settings.queue_sqlite_path, timeout=2.0)
            try:
                connection.execute("SELECT 1")
            finally:
                connection.close()
        elif url.startswith(("redis://", "rediss://", "unix://")):
            client = redis.Redis.from_url(url, socket_timeout=2.0, socket_connect_timeout=2.0)
            try:
                client.ping()
            finally:
                client.close()
        elif url.startswith(("postgresql://", "postgresql+psycopg://", "postgres://")):
            from workers.queue import postgres_database

            database = postgres_database(url)
            try:
                database.execute_sql("SELECT 1")
            finally:
                database.close()
        else:
            return "unsupported queue URL"
    except Exception as error:  # any client error means "not ready"
        return f"unreachable: {type(error).__name__}"
    return "ok"
