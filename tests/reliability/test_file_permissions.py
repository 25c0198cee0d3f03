"""The embedded default's files are the service's alone (issue 15, item 9): the data directory
0700; the SQLite database, its WAL and shared-memory files and the queue's file 0600, whatever
the umask, for a new data directory and for one an older release left world-readable."""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import text

from service.db import migrate
from service.db.engine import Database
from service.jobs import queue
from service.kit.settings import Settings


@pytest.fixture(autouse=True)
def usual_umask() -> Iterator[None]:
    previous = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(previous)


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def start(data_dir: Path) -> Settings:
    """What `serve` and `worker` do to the files: open the database, migrate, write, enqueue."""
    settings = Settings(data_dir=data_dir)
    db = Database.from_settings(settings)
    try:
        migrate.upgrade(db.engine)
        with db.write() as session:
            session.execute(text("CREATE TABLE IF NOT EXISTS probe (x INTEGER)"))
            session.execute(text("INSERT INTO probe VALUES (1)"))
        huey = queue.build_huey(settings)
        queue.job_task(huey)("00000000-0000-0000-0000-000000000000")
        queue.ping(settings)
        # While connections are open the WAL and shared-memory files exist: check them now.
        files = [
            data_dir / name
            for name in ("cdpr.sqlite3", "cdpr.sqlite3-wal", "cdpr.sqlite3-shm", "queue.sqlite3")
        ]
        for path in files:
            assert path.exists(), path
            assert mode(path) == 0o600, (path, oct(mode(path)))
        for path in data_dir.glob("queue.sqlite3*"):
            assert mode(path) == 0o600, (path, oct(mode(path)))
        huey.storage.close()
    finally:
        db.dispose()
    return settings


def test_a_new_data_directory_is_private(tmp_path: Path) -> None:
    data_dir = tmp_path / "var"
    start(data_dir)
    assert mode(data_dir) == 0o700


def test_an_old_world_readable_data_directory_is_made_private(tmp_path: Path) -> None:
    data_dir = tmp_path / "var"
    start(data_dir)
    data_dir.chmod(0o755)
    for path in data_dir.iterdir():
        path.chmod(0o644)
    start(data_dir)
    assert mode(data_dir) == 0o700
    assert all(mode(path) == 0o600 for path in data_dir.iterdir()), {
        path.name: oct(mode(path)) for path in data_dir.iterdir()
    }


def test_a_shared_directory_is_left_alone(tmp_path: Path) -> None:
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o1777)  # like /tmp: never narrowed
    Database.from_settings(
        Settings(data_dir=tmp_path / "var", database_url=f"sqlite:///{shared / 'db.sqlite3'}")
    ).dispose()
    assert mode(shared) == 0o1777 and mode(shared / "db.sqlite3") == 0o600
