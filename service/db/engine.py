"""Engine and session factories for SQLite (embedded) and PostgreSQL (by URL).

SQLite gets, on every connection: WAL, ``busy_timeout``, ``foreign_keys=ON`` and
``synchronous=NORMAL``. pysqlite's own transaction handling is switched off so that SQLAlchemy
emits ``BEGIN`` itself: reads begin DEFERRED, writes (:meth:`Database.write`) begin IMMEDIATE, so
two writers queue on the busy timeout instead of failing on a lock upgrade.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event, text
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

from service.db import jsoncodec
from service.kit import storage
from service.kit.settings import Settings

_BEGIN_OPTION = "cdpr_sqlite_begin"


def _configure_sqlite(engine: Engine, busy_timeout_ms: int) -> None:
    @event.listens_for(engine, "connect")
    def on_connect(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.isolation_level = None  # let SQLAlchemy emit BEGIN
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute(f"PRAGMA busy_timeout={int(busy_timeout_ms)}")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.close()

    @event.listens_for(engine, "begin")
    def on_begin(connection: Any) -> None:
        mode = connection.get_execution_options().get(_BEGIN_OPTION, "DEFERRED")
        connection.exec_driver_sql(f"BEGIN {mode}")


def make_engine(url: str, *, busy_timeout_ms: int = 5000, pool_size: int = 5) -> Engine:
    """An engine for ``url``; SQLite files get their directory created."""
    parsed = make_url(url)
    # JSON columns read back as written on both backends (floats stay floats: db/jsoncodec.py).
    kwargs: dict[str, Any] = {
        "pool_pre_ping": False,
        "json_serializer": jsoncodec.dumps,
        "json_deserializer": jsoncodec.loads,
    }
    if parsed.get_backend_name() == "sqlite":
        database = parsed.database
        if database and database != ":memory:":
            # Every team's data and token hashes: 0600 (SQLite gives the -wal and -shm files
            # the database file's mode), in a directory made 0700 if it is created here.
            storage.private_dir(Path(database).parent)
            storage.private_file(Path(database))
        kwargs["connect_args"] = {"check_same_thread": False}
        engine = create_engine(url, **kwargs)
        _configure_sqlite(engine, busy_timeout_ms)
        return engine
    kwargs.update(pool_size=pool_size, max_overflow=pool_size, pool_pre_ping=True)
    return create_engine(url, **kwargs)


class Database:
    """The engine plus a read session factory and a write session factory."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self.is_sqlite = engine.dialect.name == "sqlite"
        write_engine = engine.execution_options(**{_BEGIN_OPTION: "IMMEDIATE"})
        self._read = sessionmaker(bind=engine, expire_on_commit=False, autoflush=False)
        self._write = sessionmaker(bind=write_engine, expire_on_commit=False, autoflush=False)

    @classmethod
    def from_settings(cls, settings: Settings) -> Database:
        if settings.database_url is None:  # the embedded default: the data directory is ours
            storage.private_dir(settings.data_dir, tighten=True)
        return cls(
            make_engine(
                settings.resolved_database_url,
                busy_timeout_ms=settings.sqlite_busy_timeout_ms,
                pool_size=settings.db_pool_size,
            )
        )

    def read_session(self) -> Session:
        return self._read()

    def write_session(self) -> Session:
        """A session whose transactions begin IMMEDIATE on SQLite; the caller commits."""
        return self._write()

    @contextmanager
    def write(self) -> Iterator[Session]:
        """A session whose transaction begins IMMEDIATE on SQLite; commits on success."""
        session = self._write()
        try:
            with session.begin():
                yield session
        finally:
            session.close()

    def ping(self) -> None:
        with self.engine.connect() as connection:
            connection.execute(text("SELECT 1"))

    def dispose(self) -> None:
        self.engine.dispose()
