"""The bootstrap token (issue 15, item 7): a restart with a new `CDPR_BOOTSTRAP_TOKEN` replaces
the old bootstrap key instead of adding one, and a token shorter than 32 characters stops the
service at startup with a clear error (never a traceback, never the token echoed)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from pydantic import ValidationError
from starlette.testclient import TestClient

from service.db.engine import Database
from service.keys import repository
from service.keys import service as keys_service
from service.kit.security import generate_token
from service.kit.settings import MIN_BOOTSTRAP_TOKEN_LENGTH, Settings


def me(client: TestClient, token: str) -> int:
    return client.get("/api/v1/me", headers={"Authorization": f"Bearer {token}"}).status_code


def active_bootstrap_keys(database: Database) -> int:
    # By the flag (issue 23): a key that merely carries the bootstrap label is not one.
    with database.read_session() as session:
        return len(repository.active_bootstrap_keys(session, kind=keys_service.BOOTSTRAP_ENV))


def test_a_new_bootstrap_token_replaces_the_old_one(
    make_client: Callable[..., TestClient], database: Database
) -> None:
    first, second, third = (generate_token() for _ in range(3))
    client = make_client(bootstrap_token=first)
    assert me(client, first) == 200
    client = make_client(bootstrap_token=second)  # a restart with a rotated token
    assert me(client, second) == 200 and me(client, first) == 401
    client = make_client(bootstrap_token=third)
    assert me(client, third) == 200 and me(client, second) == 401 and me(client, first) == 401
    assert active_bootstrap_keys(database) == 1
    client = make_client(bootstrap_token=third)  # the same token again: nothing changes
    assert me(client, third) == 200 and active_bootstrap_keys(database) == 1


def test_keys_made_otherwise_survive_a_rotation(
    make_client: Callable[..., TestClient], database: Database
) -> None:
    with database.write_session() as session:
        other = keys_service.create_key(
            session, team_name=keys_service.DEFAULT_TEAM, scope="admin", label="ops"
        ).token
        session.commit()
    client = make_client(bootstrap_token=generate_token())
    client = make_client(bootstrap_token=generate_token())
    assert me(client, other) == 200


@pytest.mark.parametrize("token", ["x", "cdpr_" + "a" * 26])
def test_a_short_bootstrap_token_is_refused(token: str) -> None:
    assert len(token) < MIN_BOOTSTRAP_TOKEN_LENGTH == 32
    with pytest.raises(ValidationError, match="CDPR_BOOTSTRAP_TOKEN") as raised:
        Settings(bootstrap_token=token)
    assert token not in str(raised.value)
    Settings(bootstrap_token="b" * 32)  # 32 is enough


@pytest.mark.parametrize("command", [["migrate"], ["serve", "--port", "1"], ["worker"]])
def test_the_cli_stops_with_a_clear_error_on_a_short_token(
    tmp_path: Path, command: list[str]
) -> None:
    env = {key: value for key, value in os.environ.items() if not key.startswith("CDPR_")}
    env.update(CDPR_DATA_DIR=str(tmp_path), CDPR_BOOTSTRAP_TOKEN="short-secret")
    done = subprocess.run(
        [sys.executable, "-m", "cdpr_cli", *command],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2, done
    assert "CDPR_BOOTSTRAP_TOKEN" in done.stderr and "32" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert "short-secret" not in done.stderr + done.stdout
    assert not (tmp_path / "cdpr.sqlite3").exists()  # stopped before touching anything


def test_the_generated_token_is_long_enough(database: Database) -> None:
    assert len(generate_token()) >= MIN_BOOTSTRAP_TOKEN_LENGTH
    assert len(keys_service.rotate_generated_token(database)) >= MIN_BOOTSTRAP_TOKEN_LENGTH
