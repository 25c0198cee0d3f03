"""The huey instance from settings: SqliteHuey by default, RedisHuey by URL (real servers)."""

from __future__ import annotations

import uuid
from collections.abc import Callable
from pathlib import Path

import pytest
from huey import RedisHuey, SqliteHuey
from starlette.testclient import TestClient

from service.jobs.queue import build_huey
from service.kit.settings import Settings
from tests.service.conftest import (
    POSTGRES_URL,
    REDIS_URL,
    _fresh_postgres_database,
    assert_problem,
    delete_redis_keys,
)


def _round_trip(huey: object) -> None:
    from huey import Huey

    assert isinstance(huey, Huey)

    @huey.task()
    def add(a: int, b: int) -> int:
        return a + b

    add(2, 3)
    assert huey.pending_count() == 1
    task = huey.dequeue()
    assert task is not None
    huey.execute(task)
    assert huey.result(task.id) == 5
    assert huey.pending_count() == 0


def test_default_is_sqlite_huey_in_the_data_dir(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path / "var", queue_url=None)
    huey = build_huey(settings)
    assert isinstance(huey, SqliteHuey)
    assert (tmp_path / "var" / "queue.sqlite3").exists()
    _round_trip(huey)


def test_unknown_queue_url_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="CDPR_QUEUE_URL"):
        build_huey(Settings(data_dir=tmp_path, queue_url="amqp://localhost"))


def test_readiness_probes_the_storage_the_workers_use(
    tmp_path: Path, make_client: Callable[..., TestClient]
) -> None:
    """One module knows the URL rules: a `sqlite:///` queue is probed in its file."""
    path = tmp_path / "elsewhere" / "queue.sqlite3"
    client = make_client(queue_url=f"sqlite:///{path.as_posix()}")
    response = client.get("/readyz")
    assert response.status_code == 200, response.text
    assert response.json()["checks"]["queue"] == "ok" and path.exists()
    assert isinstance(
        build_huey(Settings(data_dir=tmp_path, queue_url=f"sqlite:///{path}")), SqliteHuey
    )
    problem = assert_problem(make_client(queue_url="amqp://localhost").get("/readyz"), 503)
    assert problem["checks"]["queue"] == "unsupported queue URL"


@pytest.mark.redis
@pytest.mark.skipif(REDIS_URL is None, reason="needs CDPR_TEST_REDIS_URL")
def test_redis_huey_round_trip_and_readiness(
    tmp_path: Path, make_client: Callable[..., TestClient]
) -> None:
    assert REDIS_URL is not None
    name = f"cdpr-test-{uuid.uuid4().hex[:10]}"
    settings = Settings(data_dir=tmp_path, queue_url=REDIS_URL, queue_name=name)
    huey = build_huey(settings)
    assert isinstance(huey, RedisHuey)
    try:
        _round_trip(huey)
        client = make_client(queue_url=REDIS_URL, queue_name=name)
        assert client.get("/readyz").json()["checks"]["queue"] == "ok"
    finally:
        huey.flush()
        assert delete_redis_keys(REDIS_URL, name) == 0


@pytest.mark.postgres
@pytest.mark.skipif(POSTGRES_URL is None, reason="needs CDPR_TEST_POSTGRES_URL")
def test_postgres_huey_round_trip_and_readiness(
    tmp_path: Path, make_client: Callable[..., TestClient]
) -> None:
    from huey.contrib.sql_huey import SqlStorage

    assert POSTGRES_URL is not None
    url, drop = _fresh_postgres_database(POSTGRES_URL)
    try:
        settings = Settings(data_dir=tmp_path, queue_url=url, queue_name="cdpr-test")
        huey = build_huey(settings)
        assert isinstance(huey.storage, SqlStorage)
        try:
            _round_trip(huey)
            client = make_client(queue_url=url, queue_name="cdpr-test")
            assert client.get("/readyz").json()["checks"]["queue"] == "ok"
        finally:
            huey.storage.database.close()
    finally:
        drop()
