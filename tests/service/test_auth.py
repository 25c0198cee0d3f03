"""Auth: hashed tokens, the scope matrix, bootstrap token, auth off, and team isolation."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from sqlalchemy import select
from starlette.testclient import TestClient

from service.db.engine import Database
from service.db.tables import ApiKey
from service.kit.security import hash_token
from tests.service.conftest import Team, assert_problem

IK = {"poses": [[0, 0, 1]]}


@pytest.mark.parametrize(
    "headers",
    [
        {},
        {"Authorization": "Bearer "},
        {"Authorization": "Basic dXNlcjpwYXNz"},
        {"Authorization": "Bearer cdpr_not-a-real-token"},
    ],
)
def test_missing_or_bad_token_is_401(client: TestClient, headers: dict[str, str]) -> None:
    response = client.get("/api/v1/robots", headers=headers)
    assert_problem(response, 401)
    assert response.headers["www-authenticate"] == "Bearer"


def test_tokens_are_stored_only_as_hashes(database: Database, team: Team) -> None:
    with database.read_session() as session:
        stored = set(session.scalars(select(ApiKey.token_hash)).all())
    for token in team.tokens.values():
        assert hash_token(token) in stored and token not in stored
        assert len(token) >= 40  # 256 random bits, url-safe


# (method, path, body, lowest scope allowed)
ROUTES: list[tuple[str, str, dict[str, Any] | None, str]] = [
    ("GET", "/api/v1/me", None, "read"),
    ("GET", "/api/v1/robots", None, "read"),
    ("GET", "/api/v1/robots/{robot}", None, "read"),
    ("POST", "/api/v1/robots/{robot}/ik", IK, "read"),
    ("POST", "/api/v1/robots/presets/paper", None, "write"),
    ("POST", "/api/v1/robots", "robot", "write"),
    ("GET", "/api/v1/keys", None, "admin"),
    ("POST", "/api/v1/keys", {"scope": "read"}, "admin"),
]
RANK = {"read": 0, "write": 1, "admin": 2}


@pytest.mark.parametrize(("method", "path", "body", "needed"), ROUTES)
@pytest.mark.parametrize("scope", ["read", "write", "admin"])
def test_scope_matrix(
    client: TestClient,
    team: Team,
    robot_body: dict[str, Any],
    method: str,
    path: str,
    body: Any,
    needed: str,
    scope: str,
) -> None:
    robot = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()
    url = path.format(robot=robot["id"])
    payload = robot_body if body == "robot" else body
    response = client.request(method, url, json=payload, headers=team.headers(scope))
    if RANK[scope] >= RANK[needed]:
        assert response.status_code in (200, 201), response.text
    else:
        problem = assert_problem(response, 403)
        assert needed in problem["detail"]


def test_admin_creates_lists_and_revokes_keys(
    make_client: Callable[..., TestClient], team: Team
) -> None:
    client = make_client(auth_cache_seconds=0)
    created = client.post(
        "/api/v1/keys", json={"scope": "write", "label": "ci"}, headers=team.headers("admin")
    )
    assert created.status_code == 201
    key = created.json()
    assert key["team"] == team.name and key["scope"] == "write" and key["token"]
    new_headers = {"Authorization": f"Bearer {key['token']}"}
    assert client.get("/api/v1/me", headers=new_headers).json() == {
        "team": team.name,
        "scope": "write",
        "key_id": key["id"],
    }
    listed = client.get("/api/v1/keys", headers=team.headers("admin")).json()
    assert key["id"] in [item["id"] for item in listed]
    assert all("token" not in item for item in listed)
    revoked = client.delete(f"/api/v1/keys/{key['id']}", headers=team.headers("admin"))
    assert revoked.status_code == 200 and revoked.json()["revoked_at"]
    assert_problem(client.get("/api/v1/me", headers=new_headers), 401)


def test_bootstrap_token_is_admin_of_default(make_client: Callable[..., TestClient]) -> None:
    token = "cdpr_test-bootstrap-token-0123456789abcdef"
    client = make_client(bootstrap_token=token)
    me = client.get("/api/v1/me", headers={"Authorization": f"Bearer {token}"})
    assert me.status_code == 200
    assert me.json()["team"] == "default" and me.json()["scope"] == "admin"
    make_client(bootstrap_token=token)  # a second start finds it and changes nothing


def test_auth_off_acts_as_default_admin(make_client: Callable[..., TestClient]) -> None:
    client = make_client(auth="off")
    me = client.get("/api/v1/me")
    assert me.status_code == 200 and me.json()["team"] == "default"
    assert client.post("/api/v1/robots/presets/paper").status_code == 201


def test_team_b_cannot_read_change_or_detect_team_a_robot(
    client: TestClient,
    make_team: Callable[[], Team],
    robot_body: dict[str, Any],
) -> None:
    team_a, team_b = make_team(), make_team()
    robot_body["name"] = "secret-rig"
    robot = client.post("/api/v1/robots", json=robot_body, headers=team_a.headers("write")).json()
    missing = "12345678-1234-4234-8234-123456789abc"
    b = team_b.headers("admin")
    for reference in (robot["id"], "secret-rig", "secret-rig@1"):
        # Read: exactly the answer of a robot that does not exist.
        foreign = client.get(f"/api/v1/robots/{reference}", headers=b)
        absent = client.get(f"/api/v1/robots/{missing}", headers=b)
        assert foreign.status_code == absent.status_code == 404
        assert foreign.json()["title"] == absent.json()["title"]
        assert foreign.json()["type"] == absent.json()["type"]
        assert_problem(client.post(f"/api/v1/robots/{reference}/ik", json=IK, headers=b), 404)
    assert client.get("/api/v1/robots", headers=b).json()["total"] == 0
    assert (
        client.get("/api/v1/robots", params={"name": "secret-rig"}, headers=b).json()["items"] == []
    )
    # Change: posting the same name in team B makes B's own revision 1; A's robot is untouched.
    robot_body["end_effector_mass"] = 5
    own = client.post("/api/v1/robots", json=robot_body, headers=b).json()
    assert own["revision"] == 1 and own["id"] != robot["id"]
    a_view = client.get("/api/v1/robots/secret-rig", headers=team_a.headers()).json()
    assert a_view == robot
    # And A cannot see B's.
    assert_problem(client.get(f"/api/v1/robots/{own['id']}", headers=team_a.headers()), 404)
    # Keys of another team cannot be revoked either.
    a_keys = client.get("/api/v1/keys", headers=team_a.headers("admin")).json()
    assert_problem(client.delete(f"/api/v1/keys/{a_keys[0]['id']}", headers=b), 404)
