"""The robot's `floor` over HTTP: stored with the revision, validated, used by ik's reasons."""

from __future__ import annotations

import copy
from typing import Any

from starlette.testclient import TestClient

from tests.service.conftest import Team, assert_problem

PAPER_LIKE: dict[str, Any] = {
    "name": "floored",
    "anchors": [[4, 4, 4], [-4, 4, 4], [-4, -4, 4], [4, -4, 4]],
    "cable": {"linear_density": 0.24, "diameter": 0.008},
    "tension_limits": [80, 3000],
    "end_effector_mass": 100,
    "workspace_box": {"min": [-3.5, -3.5, 0.6], "max": [3.5, 3.5, 3.0]},
    "floor": 0.5,
}


def _body(**changes: Any) -> dict[str, Any]:
    body = copy.deepcopy(PAPER_LIKE)
    body.update(changes)
    return body


def test_the_floor_is_stored_shown_and_removed(client: TestClient, team: Team) -> None:
    created = client.post("/api/v1/robots", json=_body(), headers=team.headers("write"))
    assert created.status_code == 201, created.text
    assert created.json()["floor"] == 0.5 and "warnings" not in created.json()
    shown = client.get("/api/v1/robots/floored", headers=team.headers("read")).json()
    assert shown["floor"] == 0.5
    patched = client.patch(
        "/api/v1/robots/floored", json={"floor": None}, headers=team.headers("write")
    )
    assert patched.status_code == 201, patched.text
    assert patched.json()["floor"] is None and patched.json()["revision"] == 2
    paper = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()
    assert paper["floor"] is None


def test_a_floor_at_or_above_an_anchor_is_422_naming_it(client: TestClient, team: Team) -> None:
    for floor in (4, 12.5):
        response = client.post(
            "/api/v1/robots", json=_body(floor=floor), headers=team.headers("write")
        )
        problem = assert_problem(response, 422, field="floor")
        assert "below every anchor" in problem["detail"]
    response = client.post("/api/v1/robots", json=_body(floor="low"), headers=team.headers("write"))
    assert_problem(response, 422, field="floor")


def test_a_box_below_the_floor_is_a_warning(client: TestClient, team: Team) -> None:
    box = {"min": [-3.5, -3.5, 0.2], "max": [3.5, 3.5, 3.0]}
    response = client.post(
        "/api/v1/robots",
        json=_body(name="box-under-floor", workspace_box=box),
        headers=team.headers("write"),
    )
    assert response.status_code == 201, response.text
    codes = [(w["field"], w["code"]) for w in response.json()["warnings"]]
    assert ("workspace_box.min", "box_below_floor") in codes


def test_ik_below_the_floor_says_so(client: TestClient, team: Team) -> None:
    robot = client.post(
        "/api/v1/robots", json=_body(name="ik-floor"), headers=team.headers("write")
    )
    assert robot.status_code == 201, robot.text
    answer = client.post(
        "/api/v1/robots/ik-floor/ik",
        json={"poses": [[0, 0, 0.3], [0, 0, 1]]},
        headers=team.headers("read"),
    )
    assert answer.status_code == 200, answer.text
    body = answer.json()
    assert body["status"] == ["infeasible", "ok"] and body["reason"] == ["below_floor", None]
    assert body["cable_length"][0] == [None] * 4
    (hint,) = body["hints"]
    assert "below the floor (z = 0.5 m, the robot's `floor`)" in hint
