"""Storage faults and private files.

A full disk shows up as a driver's error: SQLite's ``SQLITE_FULL`` ("database or disk is
full", or an ``SQLITE_IOERR`` when a file cannot even be extended), PostgreSQL's SQLSTATE 53100
(``disk_full``), ``OSError`` ``ENOSPC``/``EDQUOT``, Redis refusing writes at ``maxmemory`` ("OOM
command not allowed"). :func:`storage_fault` recognises
them in an exception and its causes, so that the error handler answers 507 (not 500), the job
runner waits for space instead of treating it as a brief outage, and readiness can say so.
:data:`faults` remembers the last one this process saw (readiness reports it for a while).

The embedded default's files hold every team's data and token hashes: :func:`private_dir` and
:func:`private_file` keep them to the service's user (0700, 0600).
"""

from __future__ import annotations

import errno
import os
import shutil
import stat
import threading
import time
from pathlib import Path

SQLITE_FULL = 13
SQLITE_IOERR = 10  # the primary code of SQLITE_IOERR_WRITE, _SHMSIZE, …: a full disk gives them
POSTGRES_DISK_FULL = "53100"
FULL_ERRNOS = {errno.ENOSPC, errno.EDQUOT}
_MESSAGES = (
    "database or disk is full",
    "no space left on device",
    "disk quota exceeded",
    "oom command not allowed",
)


def _causes(error: BaseException) -> list[BaseException]:
    """The error, its driver error (SQLAlchemy's ``orig``) and its causes, each once."""
    seen: list[BaseException] = []
    pending: list[BaseException | None] = [error]
    while pending:
        item = pending.pop()
        if item is None or any(item is other for other in seen) or len(seen) > 16:
            continue
        seen.append(item)
        pending.extend([getattr(item, "orig", None), item.__cause__, item.__context__])
    return seen


def storage_fault(error: BaseException) -> str | None:
    """A short reason if ``error`` (or a cause) says the storage is full, else None."""
    for item in _causes(error):
        code = getattr(item, "sqlite_errorcode", None)
        if code == SQLITE_FULL:
            return "the SQLite database or its disk is full"
        if isinstance(code, int) and code & 0xFF == SQLITE_IOERR:
            return f"a SQLite file could not be written ({item}: a full or failing disk)"
        if getattr(item, "sqlstate", None) == POSTGRES_DISK_FULL:
            return "PostgreSQL's disk is full"
        if isinstance(item, OSError) and item.errno in FULL_ERRNOS:
            return f"no space left on the device ({os.strerror(item.errno or 0)})"
        module = type(item).__module__
        if module.split(".")[0] in ("sqlite3", "psycopg", "redis", "huey", "peewee"):
            text = str(item).lower()
            for message in _MESSAGES:
                if message in text:
                    return "Redis is at its maxmemory" if message.startswith("oom") else message
    return None


class FaultLog:
    """The last storage fault this process saw, and when (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._last: tuple[str, float] | None = None

    def record(self, reason: str) -> None:
        with self._lock:
            self._last = (reason, time.monotonic())

    def recent(self, seconds: float) -> tuple[str, float] | None:
        """(reason, seconds ago) of the last fault if it is at most ``seconds`` old."""
        with self._lock:
            if self._last is None:
                return None
            reason, when = self._last
        age = time.monotonic() - when
        return (reason, age) if age <= seconds else None

    def clear(self) -> None:
        with self._lock:
            self._last = None


faults = FaultLog()


def free_bytes(path: Path) -> int | None:
    """Free bytes (for this user) on the filesystem of ``path`` or of its nearest existing
    parent; None if none exists."""
    for candidate in (path, *path.parents):
        if candidate.exists():
            return int(shutil.disk_usage(candidate).free)
    return None


def private_dir(path: Path, *, tighten: bool = False) -> None:
    """Create ``path`` (0700) if missing; with ``tighten`` (the service's own data directory),
    make an existing one 0700 too if this user owns it and it is not a shared directory (sticky,
    like /tmp)."""
    if not path.exists():
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        return
    if not tighten:
        return
    info = path.stat()
    shared = bool(info.st_mode & stat.S_ISVTX)
    if not shared and info.st_uid == os.geteuid() and stat.S_IMODE(info.st_mode) & 0o077:
        path.chmod(0o700)


def private_file(path: Path) -> None:
    """Create ``path`` empty (0600) if missing, else make it 0600 if this user owns it; SQLite
    gives the ``-wal`` and ``-shm`` files it creates the mode of the database file."""
    try:
        os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
        return
    except FileExistsError:
        pass
    for candidate in (path, Path(f"{path}-wal"), Path(f"{path}-shm"), Path(f"{path}-journal")):
        try:
            info = candidate.stat()
        except FileNotFoundError:
            continue
        if info.st_uid == os.geteuid() and stat.S_IMODE(info.st_mode) & 0o077:
            candidate.chmod(0o600)
