"""Robot revisions of requests, resolved once per process and kept while no robot changes.

Resolving a reference (an id, a name, ``name@revision``) costs a thread hop, a query, the row's
JSON config and ``Robot.from_dict`` (more than a single-pose solve: docs/benchmarks.md). So each
API process keeps what its requests resolved, keyed by (team, reference): a team never sees
another's.

Every write that changes what a reference resolves to (a new revision; an archive) bumps the
robot generation, a one-row counter, in its own transaction (``repository.invalidate``). Each
lookup reads that counter first (a primary-key lookup on a DBAPI connection the cache holds,
no ORM) and trusts its entries only if they were resolved at the same value; otherwise it drops
them all and resolves again. A change is therefore seen by every lookup that starts after the
writer's commit, in every process, with no time window.

On SQLite the counter is read on the event loop (in process, no thread hop), once per turn of
the loop. On PostgreSQL it is a round trip, awaited on the event loop on an asynchronous
psycopg connection (another driver: in a worker thread); lookups that arrive while a read is in
flight share the next read (which starts after they arrived, so it sees every commit before
them), so a burst of requests costs about one read per round trip.
"""

from __future__ import annotations

import asyncio
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import anyio.to_thread
import psycopg
from starlette.concurrency import run_in_threadpool

from cdpr.robot import Robot
from service.db.engine import Database
from service.db.tables import iso
from service.kit.security import Principal
from service.robots import repository
from service.robots.service import (
    LoadedRobot,
    canonical,
    default_statics,
    resolve,
    to_public,
)


@dataclass(frozen=True)
class CachedRobot:
    """A resolved reference: the core robot and the public body of its revision."""

    loaded: LoadedRobot
    public: dict[str, Any]
    generation: int


class _GenerationReader:
    """The robot generation, read on a DBAPI connection of its own (opened at first use, out
    of the engine's pool; reopened after an error)."""

    def __init__(self, db: Database) -> None:
        self.db = db
        self.inline = db.is_sqlite
        url = db.engine.url
        self._async_dsn: str | None = None
        if url.get_backend_name() == "postgresql" and url.get_driver_name() == "psycopg":
            self._async_dsn = url.set(drivername="postgresql").render_as_string(hide_password=False)
        self._async: psycopg.AsyncConnection[Any] | None = None  # on self._loop
        self._connection: Any = None
        self._lock = threading.Lock()
        # Coalesced reads (PostgreSQL), on the event loop that asks.
        self._loop: asyncio.AbstractEventLoop | None = None
        self._running: asyncio.Future[int] | None = None
        self._next: asyncio.Future[int] | None = None
        self._task: asyncio.Task[None] | None = None  # the read in flight (held: not collected)
        self._turn_value: int | None = None  # SQLite: the value read in this turn of the loop

    def read(self) -> int:
        with self._lock:
            try:
                if self._connection is None:
                    connection = self.db.engine.raw_connection()
                    if not self.inline:  # no transaction left open between reads
                        connection.driver_connection.autocommit = True  # type: ignore[union-attr]
                    connection.detach()  # held for the life of the cache, not the pool's
                    self._connection = connection
                cursor = self._connection.cursor()
                try:
                    return repository.read_generation(cursor)
                finally:
                    cursor.close()
            except Exception:
                self._close()
                raise

    async def current(self) -> int:
        """A value read after the request asking for it arrived."""
        loop = asyncio.get_running_loop()
        if self.inline:
            # One read per turn of the event loop: whatever runs in this turn, or in the next
            # before the reset (scheduled right after the read, so queued before the next
            # turn's I/O callbacks), was started by I/O the loop saw before the read.
            if self._turn_value is None or self._loop is not loop:
                self._loop = loop
                self._turn_value = self.read()
                loop.call_soon(self._end_turn)
            return self._turn_value
        if self._loop is not loop:  # first use, or a new event loop (tests)
            self._drop_async()
            self._loop, self._running, self._next = loop, None, None
        if self._running is None:
            future = self._running = loop.create_future()
            self._task = loop.create_task(self._run(future))
        else:  # the read in flight began before this call: wait for the next one
            if self._next is None:
                self._next = loop.create_future()
            future = self._next
        return await asyncio.shield(future)

    def _end_turn(self) -> None:
        self._turn_value = None

    async def _read_async(self) -> int:
        """The value, on the asynchronous connection of this event loop."""
        if self._async_dsn is None:
            return await anyio.to_thread.run_sync(self.read)
        try:
            if self._async is None:
                self._async = await psycopg.AsyncConnection.connect(
                    self._async_dsn, autocommit=True
                )
            return await repository.read_generation_async(self._async)
        except Exception:
            self._drop_async()
            raise

    def _drop_async(self) -> None:
        connection, self._async = self._async, None
        if connection is not None:
            connection.pgconn.finish()  # closes the socket without the loop it was made on

    async def _run(self, future: asyncio.Future[int]) -> None:
        try:
            future.set_result(await self._read_async())
        except BaseException as error:  # every waiter gets it; the next read reconnects
            future.set_exception(error)
            future.exception()  # marked retrieved: a waiter may have gone away
        finally:
            following, self._next = self._next, None
            self._running = following
            if following is not None:
                self._task = asyncio.get_running_loop().create_task(self._run(following))

    def _close(self) -> None:
        connection, self._connection = self._connection, None
        if connection is not None:
            try:
                connection.close()
            except Exception:
                pass

    def close(self) -> None:
        with self._lock:
            self._close()
        self._drop_async()


class RobotCache:
    """(team, reference) -> :class:`CachedRobot`, valid while the robot generation is the one
    it was resolved at; bounded (the least recently added entries go first), thread-safe."""

    def __init__(self, max_entries: int = 4096) -> None:
        self.max_entries = max_entries
        self.generation = -1  # of every entry held
        self._entries: OrderedDict[tuple[str, str], CachedRobot] = OrderedDict()
        self._lock = threading.Lock()
        self._reader: _GenerationReader | None = None
        self.resolutions = 0  # references resolved from the database (for tests and metrics)

    def reader(self, db: Database) -> _GenerationReader:
        reader = self._reader
        if reader is None or reader.db is not db:
            with self._lock:
                if self._reader is None or self._reader.db is not db:
                    if self._reader is not None:
                        self._reader.close()
                    self._reader = _GenerationReader(db)
                reader = self._reader
        return reader

    def get(self, team_id: str, reference: str, generation: int) -> CachedRobot | None:
        if generation != self.generation:
            with self._lock:
                if generation > self.generation:
                    self._entries.clear()
                    self.generation = generation
            return None
        entry = self._entries.get((team_id, canonical(reference)))
        if entry is None or entry.generation != generation:
            return None
        return entry

    def put(self, team_id: str, reference: str, entry: CachedRobot) -> None:
        with self._lock:
            if entry.generation != self.generation:
                return  # resolved at a generation already left
            self._entries[(team_id, canonical(reference))] = entry
            while len(self._entries) > self.max_entries:
                self._entries.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()

    def close(self) -> None:
        """Close the connection of the generation reads (the app's shutdown)."""
        with self._lock:
            reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()


def _resolve(
    db: Database, cache: RobotCache, principal: Principal, reference: str, generation: int
) -> CachedRobot:
    with db.read_session() as session:
        row = resolve(session, principal, reference)
        entry = CachedRobot(
            loaded=LoadedRobot(
                id=row.id,
                team_id=row.team_id,
                robot=Robot.from_dict(row.config),
                archived_at=iso(row.archived_at),
                statics=default_statics(row),
            ),
            public=to_public(row),
            generation=generation,
        )
    cache.resolutions += 1
    cache.put(principal.team_id, reference, entry)
    return entry


async def lookup(
    db: Database, cache: RobotCache, principal: Principal, reference: str
) -> CachedRobot:
    """The caller's robot revision behind ``reference``: from the cache when no robot changed
    since it was resolved, else from the database in the thread pool (404 if the team has none
    of that reference; a miss is not cached)."""
    # Read before resolving: a write committed in between makes the entry stale at once.
    generation = await cache.reader(db).current()
    entry = cache.get(principal.team_id, reference, generation)
    if entry is not None:
        return entry
    return await run_in_threadpool(_resolve, db, cache, principal, reference, generation)
