"""Fixtures of the service tests: a migrated database (SQLite, and PostgreSQL when
CDPR_TEST_POSTGRES_URL is set: the whole suite then runs twice), apps and tokens.

Each run gets a fresh PostgreSQL database, dropped afterwards. Tests isolate themselves by
creating their own teams (random names), so nothing is shared between them but the schema.
"""

from __future__ import annotations

import copy
import os
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import psycopg
import pytest
from sqlalchemy.engine import make_url

from service.app import create_app
from service.db import migrate
from service.db.engine import Database, make_engine
from service.keys import service as keys_service
from service.kit.settings import Settings

if TYPE_CHECKING:
    # Imported lazily: this conftest loads before tests/conftest.py's warning filter applies.
    from starlette.testclient import TestClient

POSTGRES_URL = os.environ.get("CDPR_TEST_POSTGRES_URL")
REDIS_URL = os.environ.get("CDPR_TEST_REDIS_URL")
BACKENDS = ["sqlite"] + (
    [pytest.param("postgresql", marks=pytest.mark.postgres)] if POSTGRES_URL else []
)


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cdpr-data")


def _fresh_postgres_database(base_url: str) -> tuple[str, Callable[[], None]]:
    url = make_url(base_url)
    name = f"cdpr_test_{uuid.uuid4().hex[:12]}"
    admin_dsn = url.set(drivername="postgresql").render_as_string(hide_password=False)
    with psycopg.connect(admin_dsn, autocommit=True) as connection:
        connection.execute(f'CREATE DATABASE "{name}"')

    def drop() -> None:
        with psycopg.connect(admin_dsn, autocommit=True) as connection:
            connection.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')

    return url.set(database=name).render_as_string(hide_password=False), drop


def delete_redis_keys(url: str, name: str) -> int:
    """Delete every key of the huey queue ``name``; how many remain (0 unless another process
    is writing). RedisHuey keys carry the name without the characters outside [A-Za-z0-9_]."""
    import re

    import redis

    patterns = {f"*{name}*", f"*{re.sub('[^A-Za-z0-9_]', '', name)}*"}
    connection = redis.Redis.from_url(url)
    try:
        for pattern in patterns:
            keys = list(connection.scan_iter(match=pattern))
            if keys:
                connection.delete(*keys)
        return sum(len(list(connection.scan_iter(match=pattern))) for pattern in patterns)
    finally:
        connection.close()


@pytest.fixture(scope="session", params=BACKENDS)
def database_url(request: pytest.FixtureRequest, data_dir: Path) -> Iterator[str]:
    if request.param == "sqlite":
        yield f"sqlite:///{(data_dir / f'service-{uuid.uuid4().hex[:8]}.sqlite3').as_posix()}"
        return
    assert POSTGRES_URL is not None
    url, drop = _fresh_postgres_database(POSTGRES_URL)
    try:
        yield url
    finally:
        drop()


@pytest.fixture(scope="session")
def database(database_url: str) -> Iterator[Database]:
    """The schema built by the migrations (never create_all)."""
    db = Database(make_engine(database_url))
    migrate.upgrade(db.engine)
    try:
        yield db
    finally:
        db.dispose()


@pytest.fixture
def make_settings(database_url: str, data_dir: Path) -> Callable[..., Settings]:
    def build(**overrides: Any) -> Settings:
        values: dict[str, Any] = {
            "data_dir": data_dir,
            "database_url": database_url,
            "queue_url": None,
            "auth": "on",
            "bootstrap_token": None,
            "auth_cache_seconds": 5.0,
        }
        values.update(overrides)
        return Settings(**values)

    return build


class JobQueue:
    """The queue of the in-process apps: records enqueued job ids; :meth:`run` executes them
    here, with the same runner a worker uses (no worker process: fast, deterministic)."""

    def __init__(self, database: Database, settings: Settings) -> None:
        self.database = database
        self.settings = settings
        self.pending: list[str] = []

    def enqueue(self, job_id: str) -> None:
        self.pending.append(job_id)

    def run(self) -> dict[str, str]:
        """Run every pending job (and any they enqueue) to its end: {job id: outcome}."""
        from workers import runner

        outcomes: dict[str, str] = {}
        while self.pending:
            job_id = self.pending.pop(0)
            outcomes[job_id] = runner.execute(
                self.database, self.settings, job_id, enqueue=self.enqueue
            )
        return outcomes


@pytest.fixture
def job_queue(make_settings: Callable[..., Settings], database: Database) -> JobQueue:
    return JobQueue(database, make_settings(job_heartbeat_seconds=0.2))


@pytest.fixture
def make_client(
    make_settings: Callable[..., Settings], database: Database, job_queue: JobQueue
) -> Iterator[Callable[..., TestClient]]:
    """``make_client(**settings)``: a client of a fresh app (lifespan run) on the test database;
    its jobs go to ``job_queue`` (``job_queue.run()`` executes them)."""
    from starlette.testclient import TestClient

    clients: list[TestClient] = []

    def build(**overrides: Any) -> TestClient:
        app = create_app(make_settings(**overrides), database=database, enqueue=job_queue.enqueue)
        client = TestClient(app, raise_server_exceptions=False)
        client.__enter__()
        clients.append(client)
        return client

    yield build
    for client in clients:
        client.__exit__(None, None, None)


@pytest.fixture
def client(make_client: Callable[..., TestClient]) -> TestClient:
    return make_client()


@dataclass(frozen=True)
class Team:
    name: str
    tokens: dict[str, str]

    def headers(self, scope: str = "admin") -> dict[str, str]:
        return {"Authorization": f"Bearer {self.tokens[scope]}"}


@pytest.fixture
def make_team(database: Database) -> Callable[[], Team]:
    """A new team with one token per scope."""

    def build() -> Team:
        name = f"team-{uuid.uuid4().hex[:10]}"
        tokens = {}
        for scope in ("read", "write", "admin"):
            with database.write_session() as session:
                tokens[scope] = keys_service.create_key(session, team_name=name, scope=scope).token
        return Team(name=name, tokens=tokens)

    return build


@pytest.fixture
def team(make_team: Callable[[], Team]) -> Team:
    return make_team()


PAPER_BODY: dict[str, Any] = {
    "name": "paper-copy",
    "anchors": [[4, 4, 4], [-4, 4, 4], [-4, -4, 4], [4, -4, 4]],
    "cable": {"linear_density": 0.24, "axial_stiffness": None, "diameter": 0.008},
    "tension_limits": [80, 3000],
    "end_effector_mass": 100,
    "workspace_box": {"min": [-3.5, -3.5, 0.2], "max": [3.5, 3.5, 3.0]},
}


@pytest.fixture
def robot_body() -> dict[str, Any]:
    # A deep copy: a test that edits `anchors[0][0]` must not change the body of later tests.
    return copy.deepcopy(PAPER_BODY)


def assert_problem(response: Any, status: int, *, field: str | None = None) -> dict[str, Any]:
    """The response is problem+json with ``status`` (and names ``field`` among its errors)."""
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body = response.json()
    assert body["status"] == status
    for key in ("type", "title", "detail"):
        assert isinstance(body[key], str) and body[key]
    if field is not None:
        fields = [error["field"] for error in body.get("errors", [])]
        assert field in fields, fields
    return dict(body)
