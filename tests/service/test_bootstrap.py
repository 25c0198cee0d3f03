"""What `serve` prepares, and revision numbers under concurrent writers."""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cdpr import presets
from service.bootstrap import prepare
from service.db.engine import Database
from service.keys import service as keys_service
from service.kit.security import Principal
from service.kit.settings import Settings
from service.robots import repository
from service.robots import service as robots_service
from tests.service.conftest import Team


def test_embedded_prepare_makes_paper_once_and_rotates_the_generated_token(tmp_path: Path) -> None:
    settings = Settings(
        data_dir=tmp_path, database_url=None, queue_url=None, auth="on", bootstrap_token=None
    )
    db = Database.from_settings(settings)
    try:
        first = prepare(settings, db)
        second = prepare(settings, db)
        assert first.paper_robot_id == second.paper_robot_id is not None
        assert first.generated_token and second.generated_token
        with db.read_session() as session:
            assert keys_service.authenticate(session, first.generated_token) is None  # revoked
            principal = keys_service.authenticate(session, second.generated_token)
            assert principal is not None and principal.scope == "admin"
            assert principal.team_name == "default"
            team = keys_service.ensure_team(session, "default")
            paper = repository.by_name(session, team_id=team.id, name="paper")
            assert paper is not None and paper.revision == 1
    finally:
        db.dispose()


def test_prepare_with_a_configured_token_generates_none(tmp_path: Path) -> None:
    settings = Settings(
        data_dir=tmp_path,
        database_url=None,
        queue_url=None,
        bootstrap_token="cdpr_configured-token-0123456789abcdef",
    )
    db = Database.from_settings(settings)
    try:
        prepared = prepare(settings, db)
        assert prepared.generated_token is None and prepared.paper_robot_id is not None
    finally:
        db.dispose()


def test_scale_out_prepare_only_migrates(
    make_settings: Callable[..., Settings], database: Database, database_url: str
) -> None:
    if database_url.startswith("sqlite"):
        settings = make_settings(queue_url="redis://127.0.0.1:1/0")  # anything not embedded
    else:
        settings = make_settings()
    prepared = prepare(settings, database)
    assert prepared.generated_token is None and prepared.paper_robot_id is None


def test_concurrent_revisions_get_distinct_numbers(database: Database, team: Team) -> None:
    with database.read_session() as session:
        found = keys_service.authenticate(session, team.tokens["write"])
    assert found is not None
    principal: Principal = found
    robot = presets.paper().with_changes(name="contended")
    numbers: list[int] = []
    failures: list[Any] = []

    def writer() -> None:
        for _ in range(3):
            try:
                with database.write_session() as session:
                    numbers.append(
                        robots_service.create_revision(session, principal, robot).revision
                    )
            except Exception as error:  # reported below
                failures.append(error)

    threads = [threading.Thread(target=writer) for _ in range(6)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert failures == []
    assert sorted(numbers) == list(range(1, 19))
