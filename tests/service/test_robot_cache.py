"""The per-process cache of resolved robot references (service.robots.cache): hits, team
isolation, and invalidation across processes by the robot generation.

Two apps on one database stand for two API processes: each has its own cache and its own
connection for the generation reads, and they share nothing else.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from starlette.testclient import TestClient

from service.db.engine import Database
from service.robots import repository
from service.robots.deps import ROBOT_CACHE
from tests.service.conftest import Team, assert_problem


def _ik(client: TestClient, team: Team, reference: str) -> dict[str, Any]:
    response = client.post(
        f"/api/v1/robots/{reference}/ik",
        json={"poses": [[0.5, 0.2, 1.0]], "fields": ["cable_length"]},
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    return dict(response.json())


def _resolutions(client: TestClient) -> int:
    return int(ROBOT_CACHE.of(client.app).resolutions)


def test_each_reference_is_resolved_once_while_no_robot_changes(
    client: TestClient, team: Team, robot_body: dict[str, Any]
) -> None:
    created = client.post("/api/v1/robots", json=robot_body, headers=team.headers("write")).json()
    references = ["paper-copy", "paper-copy@1", created["id"], created["id"].upper()]
    for reference in references:
        assert _ik(client, team, reference)["robot_id"] == created["id"]
    before = _resolutions(client)
    for _ in range(3):
        for reference in references:
            assert _ik(client, team, reference)["robot_id"] == created["id"]
            got = client.get(f"/api/v1/robots/{reference}", headers=team.headers("read"))
            assert got.status_code == 200 and got.json() == created
    # Another team's write bumps the generation too (the suite shares the database): allow
    # one round of re-resolution, not one per request.
    assert _resolutions(client) - before <= len(references)


def test_a_new_revision_is_seen_at_once_by_every_process(
    make_client: Callable[..., TestClient], team: Team, robot_body: dict[str, Any]
) -> None:
    writer, other = make_client(), make_client()
    first = writer.post("/api/v1/robots", json=robot_body, headers=team.headers("write")).json()
    for client in (writer, other):  # both cache `paper-copy` -> revision 1
        assert _ik(client, team, "paper-copy")["robot_id"] == first["id"]
        assert client.get("/api/v1/robots/paper-copy", headers=team.headers()).json() == first
    robot_body["end_effector_mass"] = 120
    second = writer.post("/api/v1/robots", json=robot_body, headers=team.headers("write")).json()
    assert second["revision"] == 2
    for client in (other, writer):
        assert _ik(client, team, "paper-copy")["robot_id"] == second["id"]
        assert client.get("/api/v1/robots/paper-copy", headers=team.headers()).json() == second
        # An id and name@revision still name their revision.
        assert _ik(client, team, "paper-copy@1")["robot_id"] == first["id"]
        assert _ik(client, team, first["id"])["robot_id"] == first["id"]


def test_invalidate_drops_every_process_entries(
    make_client: Callable[..., TestClient],
    database: Database,
    team: Team,
    robot_body: dict[str, Any],
) -> None:
    """``repository.invalidate`` (what an archive calls in its transaction) makes every
    process resolve again, even a reference by id."""
    one, two = make_client(), make_client()
    created = one.post("/api/v1/robots", json=robot_body, headers=team.headers("write")).json()
    for client in (one, two):
        _ik(client, team, created["id"])
    counts = [_resolutions(client) for client in (one, two)]
    with database.write() as session:
        repository.invalidate(session)
    for client, count in zip((one, two), counts, strict=True):
        _ik(client, team, created["id"])
        assert _resolutions(client) == count + 1


def test_teams_never_share_an_entry(
    client: TestClient, make_team: Callable[[], Team], robot_body: dict[str, Any]
) -> None:
    alice, bob = make_team(), make_team()
    mine = client.post("/api/v1/robots", json=robot_body, headers=alice.headers("write")).json()
    _ik(client, alice, mine["id"])  # cached for alice
    for reference in (mine["id"], "paper-copy", "paper-copy@1"):
        assert_problem(client.get(f"/api/v1/robots/{reference}", headers=bob.headers()), 404)
        response = client.post(
            f"/api/v1/robots/{reference}/ik", json={"poses": [[0, 0, 1]]}, headers=bob.headers()
        )
        assert_problem(response, 404)
    robot_body["end_effector_mass"] = 90
    theirs = client.post("/api/v1/robots", json=robot_body, headers=bob.headers("write")).json()
    assert _ik(client, bob, "paper-copy")["robot_id"] == theirs["id"]
    assert _ik(client, alice, "paper-copy")["robot_id"] == mine["id"]


def test_a_missing_robot_is_not_cached(
    client: TestClient, team: Team, robot_body: dict[str, Any]
) -> None:
    assert_problem(client.get("/api/v1/robots/paper-copy", headers=team.headers()), 404)
    created = client.post("/api/v1/robots", json=robot_body, headers=team.headers("write")).json()
    assert client.get("/api/v1/robots/paper-copy", headers=team.headers()).json() == created
