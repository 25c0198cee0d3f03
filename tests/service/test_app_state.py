"""The app's objects: put once each by create_app, read back by their typed keys."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from starlette.applications import Starlette

from service.app import create_app
from service.db.deps import DATABASE
from service.db.engine import Database
from service.kit.deps import SETTINGS
from service.kit.settings import Settings
from service.kit.state import AppState, StateKey, install
from tests.service.conftest import JobQueue


def test_create_app_puts_each_object_once_and_keeps_nothing_else_in_app_state(
    make_settings: Callable[..., Settings], database: Database, job_queue: JobQueue
) -> None:
    settings = make_settings()
    app = create_app(settings, database=database, enqueue=job_queue.enqueue)
    assert SETTINGS.of(app) is settings and DATABASE.of(app) is database
    assert list(vars(app.state)["_state"]) == ["objects"]


def test_a_key_is_put_once_and_a_missing_one_is_named() -> None:
    app = Starlette()
    state = AppState()
    install(app, state)
    count: StateKey[int] = StateKey("count")
    state.put(count, 3)
    assert count.of(app) == 3
    with pytest.raises(RuntimeError, match="count is set already"):
        state.put(count, 4)
    with pytest.raises(LookupError, match="the app has no settings"):
        StateKey[Settings]("settings").of(app)
