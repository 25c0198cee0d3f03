"""End-to-end fixtures: a real API process and real worker processes (see harness.py)."""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.e2e.harness import Stack
from tests.service.conftest import (
    POSTGRES_URL,
    REDIS_URL,
    _fresh_postgres_database,
    delete_redis_keys,
)

BACKENDS = ["sqlite"] + (
    [pytest.param("postgres+redis", marks=pytest.mark.postgres)]
    if POSTGRES_URL and REDIS_URL
    else []
)


@pytest.fixture(params=BACKENDS)
def stack_env(request: pytest.FixtureRequest) -> Iterator[dict[str, str]]:
    """Environment of a deployment: embedded default, or PostgreSQL + Redis (fresh database,
    fresh key prefix, both removed afterwards)."""
    if request.param == "sqlite":
        yield {}
        return
    assert POSTGRES_URL is not None and REDIS_URL is not None
    url, drop = _fresh_postgres_database(POSTGRES_URL)
    name = f"cdpr-e2e-{uuid.uuid4().hex[:8]}"
    try:
        yield {"CDPR_DATABASE_URL": url, "CDPR_QUEUE_URL": REDIS_URL, "CDPR_QUEUE_NAME": name}
    finally:
        delete_redis_keys(REDIS_URL, name)
        drop()


@pytest.fixture
def make_stack(tmp_path: Path, stack_env: dict[str, str]) -> Iterator[Callable[..., Stack]]:
    """``make_stack(workers=1, **env)``: the API started, ``workers`` workers started;
    ``with_worker``: the API's own worker too (`cdpr-sag serve` as `make run` runs it)."""
    stacks: list[Stack] = []

    def build(workers: int = 1, threads: int = 1, with_worker: bool = False, **env: str) -> Stack:
        data_dir = tmp_path / f"stack-{len(stacks)}"
        data_dir.mkdir()
        stack = Stack(data_dir, {**stack_env, **env})
        stacks.append(stack)
        stack.start_api(with_worker=with_worker)
        for _ in range(workers):
            stack.start_worker(threads)
        return stack

    yield build
    for stack in stacks:
        stack.stop()
