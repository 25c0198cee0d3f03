"""Migrations and the SQLite connection settings."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from alembic.script import ScriptDirectory
from sqlalchemy import inspect, text

from service.db import migrate
from service.db.engine import Database, make_engine


def test_migrations_upgrade_downgrade_upgrade(tmp_path: Path) -> None:
    db = Database(make_engine(f"sqlite:///{tmp_path / 'm.sqlite3'}"))
    try:
        migrate.upgrade(db.engine)
        assert {
            "teams",
            "api_keys",
            "robots",
            "jobs",
            "datasets",
            "dataset_chunks",
            "models",
            "model_versions",
            "model_aliases",
            "job_artifacts",
        } <= set(inspect(db.engine).get_table_names())
        migrate.downgrade(db.engine, "base")
        assert "robots" not in inspect(db.engine).get_table_names()
        migrate.upgrade(db.engine)
        migrate.upgrade(db.engine)  # idempotent
        with db.engine.connect() as connection:
            version = connection.execute(text("SELECT version_num FROM alembic_version")).scalar()
        script = ScriptDirectory.from_config(migrate.alembic_config())
        assert version == script.get_current_head()
    finally:
        db.dispose()


def test_schema_matches_the_models(database: Database) -> None:
    from alembic.autogenerate import compare_metadata
    from alembic.migration import MigrationContext

    from service.db.tables import Base

    with database.engine.connect() as connection:
        differences = compare_metadata(MigrationContext.configure(connection), Base.metadata)
    assert differences == []


def test_sqlite_pragmas_on_every_connection(tmp_path: Path) -> None:
    db = Database(make_engine(f"sqlite:///{tmp_path / 'p.sqlite3'}", busy_timeout_ms=4321))
    try:
        with db.engine.connect() as connection:
            values = {
                name: connection.exec_driver_sql(f"PRAGMA {name}").scalar()
                for name in ("journal_mode", "busy_timeout", "foreign_keys", "synchronous")
            }
        assert values == {
            "journal_mode": "wal",
            "busy_timeout": 4321,
            "foreign_keys": 1,
            "synchronous": 1,
        }  # 1 = NORMAL
    finally:
        db.dispose()


def test_write_sessions_begin_immediate(tmp_path: Path) -> None:
    path = tmp_path / "w.sqlite3"
    db = Database(make_engine(f"sqlite:///{path}"))
    migrate.upgrade(db.engine)
    try:
        with db.write() as session:
            session.execute(text("SELECT 1 FROM teams"))  # a read, yet the write lock is held
            other = sqlite3.connect(path, timeout=0, isolation_level=None)
            with pytest.raises(sqlite3.OperationalError, match="locked"):
                other.execute("BEGIN IMMEDIATE")
            other.close()
        with db.read_session() as session:
            session.execute(text("SELECT 1 FROM teams"))  # deferred: no write lock
            other = sqlite3.connect(path, timeout=0, isolation_level=None)
            other.execute("BEGIN IMMEDIATE")
            other.execute("ROLLBACK")
            other.close()
    finally:
        db.dispose()


def test_migrations_found_in_the_working_directory_when_installed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A non-editable install (the Docker image) has alembic.ini and migrations/ in its cwd."""
    import shutil

    root = Path(migrate.__file__).resolve().parents[2]
    app_dir = tmp_path / "app"
    app_dir.mkdir()
    shutil.copy(root / "alembic.ini", app_dir / "alembic.ini")
    shutil.copytree(root / "migrations", app_dir / "migrations")
    monkeypatch.setattr(migrate, "__file__", str(tmp_path / "site-packages/service/db/migrate.py"))
    monkeypatch.chdir(app_dir)
    db = Database(make_engine(f"sqlite:///{tmp_path / 'installed.sqlite3'}"))
    try:
        migrate.upgrade(db.engine)
        assert "robots" in inspect(db.engine).get_table_names()
    finally:
        db.dispose()
