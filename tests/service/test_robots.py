"""Robot registry: revisions, references, presets and validation through the ASGI app."""

from __future__ import annotations

from typing import Any

import pytest
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.robot import Robot
from tests.service.conftest import Team, assert_problem


def test_create_returns_the_normalised_configuration(
    client: TestClient, team: Team, robot_body: dict[str, Any]
) -> None:
    response = client.post("/api/v1/robots", json=robot_body, headers=team.headers("write"))
    assert response.status_code == 201, response.text
    body = response.json()
    assert body["revision"] == 1 and body["name"] == "paper-copy"
    assert body["anchors"][0] == [4.0, 4.0, 4.0]
    assert body["external_force"] == [0.0, 0.0, 0.0] and body["gravity"] == 9.80665
    stored = {k: v for k, v in body.items() if k not in ("id", "revision", "created_at")}
    assert Robot.from_dict(stored) == presets.paper().with_changes(name="paper-copy")


def test_posting_a_name_again_creates_the_next_revision(
    client: TestClient, team: Team, robot_body: dict[str, Any]
) -> None:
    headers = team.headers("write")
    first = client.post("/api/v1/robots", json=robot_body, headers=headers).json()
    robot_body["end_effector_mass"] = 120
    second = client.post("/api/v1/robots", json=robot_body, headers=headers).json()
    assert second["revision"] == 2 and second["id"] != first["id"]
    # The first revision never changes.
    again = client.get(f"/api/v1/robots/{first['id']}", headers=headers).json()
    assert again == first
    assert client.get("/api/v1/robots/paper-copy", headers=headers).json()["id"] == second["id"]
    assert client.get("/api/v1/robots/paper-copy@1", headers=headers).json() == first
    assert_problem(client.get("/api/v1/robots/paper-copy@3", headers=headers), 404)
    listing = client.get("/api/v1/robots", headers=headers).json()
    assert [item["id"] for item in listing["items"]] == [second["id"]]
    history = client.get("/api/v1/robots", params={"name": "paper-copy"}, headers=headers).json()
    assert [item["revision"] for item in history["items"]] == [1, 2]
    assert history["total"] == 2


def test_list_is_paginated(client: TestClient, team: Team, robot_body: dict[str, Any]) -> None:
    headers = team.headers("write")
    for index in range(3):
        robot_body["name"] = f"robot-{index}"
        assert client.post("/api/v1/robots", json=robot_body, headers=headers).status_code == 201
    page = client.get("/api/v1/robots", params={"limit": 2, "offset": 1}, headers=headers).json()
    assert [item["name"] for item in page["items"]] == ["robot-1", "robot-2"]
    assert page["total"] == 3


@pytest.mark.parametrize("preset", sorted(presets.PRESETS))
def test_presets(client: TestClient, team: Team, preset: str) -> None:
    response = client.post(f"/api/v1/robots/presets/{preset}", headers=team.headers("write"))
    assert response.status_code == 201, response.text
    body = response.json()
    assert body["name"] == preset
    stored = {k: v for k, v in body.items() if k not in ("id", "revision", "created_at")}
    assert Robot.from_dict(stored) == presets.get(preset)


def test_preset_under_another_name_and_unknown_preset(client: TestClient, team: Team) -> None:
    headers = team.headers("write")
    renamed = client.post(
        "/api/v1/robots/presets/paper", params={"name": "site-a"}, headers=headers
    )
    assert renamed.status_code == 201 and renamed.json()["name"] == "site-a"
    problem = assert_problem(client.post("/api/v1/robots/presets/nope", headers=headers), 404)
    assert "paper" in problem["detail"]


def _mutate(body: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    target: Any = body
    keys = path.split(".")
    for key in keys[:-1]:
        target = target[int(key)] if key.isdigit() else target[key]
    last = keys[-1]
    if value is ...:
        del target[last]
    elif last.isdigit():
        target[int(last)] = value
    else:
        target[last] = value
    return body


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        ("anchors.1", [4, 4, 4], "anchors"),  # anchors coincide (core)
        ("tension_limits", [3000, 80], "tension_limits"),  # tau_min >= tau_max (core)
        ("tension_limits", [100, 100], "tension_limits"),
        ("anchors", [[0, 0, 4], [1, 0, 4]], "anchors"),  # fewer than 3 cables
        ("anchors.0", [1, 2], "anchors[0]"),  # wrong shape
        ("cable.linear_density", -1, "cable.linear_density"),
        ("cable.axial_stiffness", 0, "cable.axial_stiffness"),
        ("end_effector_mass", "heavy", "end_effector_mass"),
        ("tension_limits", [80], "tension_limits"),
        ("name", "", "name"),
        ("name", "has space", "name"),
        ("name", "12345678-1234-1234-1234-123456789abc", "name"),  # shaped like an id
        ("name", "presets", "name"),
        ("cable", ..., "cable"),  # missing
        ("workspace_box", {"min": [0, 0, 0], "max": [0, 1, 1]}, "workspace_box.min"),
        ("external_force", [0, 0, 1e12], "external_force[2]"),
        ("colour", "red", "colour"),  # unknown field
    ],
)
def test_bad_configurations_are_422_naming_the_field(
    client: TestClient,
    team: Team,
    robot_body: dict[str, Any],
    path: str,
    value: Any,
    field: str,
) -> None:
    body = _mutate(robot_body, path, value)
    response = client.post("/api/v1/robots", json=body, headers=team.headers("write"))
    problem = assert_problem(response, 422, field=field)
    assert problem["type"] == "/problems/validation-error"


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_422(client: TestClient, team: Team, literal: str) -> None:
    text = (
        '{"name": "x", "anchors": [[4,4,4],[-4,4,4],[-4,-4,4],[4,-4,4]], '
        '"cable": {"linear_density": 0.24}, "tension_limits": [80, 3000], '
        f'"end_effector_mass": {literal}}}'
    )
    response = client.post(
        "/api/v1/robots",
        content=text,
        headers={**team.headers("write"), "Content-Type": "application/json"},
    )
    assert_problem(response, 422, field="end_effector_mass")


def test_malformed_json_is_400(client: TestClient, team: Team) -> None:
    response = client.post(
        "/api/v1/robots",
        content=b'{"name": "x",',
        headers={**team.headers("write"), "Content-Type": "application/json"},
    )
    problem = assert_problem(response, 400, field="body")
    assert problem["type"] == "/problems/malformed-json"


def test_form_body_is_415(client: TestClient, team: Team) -> None:
    response = client.post(
        "/api/v1/robots",
        content=b"name=x",
        headers={**team.headers("write"), "Content-Type": "application/x-www-form-urlencoded"},
    )
    assert_problem(response, 415)


def test_unknown_robot_is_404(client: TestClient, team: Team) -> None:
    for reference in ("no-such-robot", "12345678-1234-1234-1234-123456789abc", "x@7"):
        assert_problem(client.get(f"/api/v1/robots/{reference}", headers=team.headers()), 404)


def test_unknown_route_is_problem_json(client: TestClient, team: Team) -> None:
    assert_problem(client.get("/api/v1/nothing-here", headers=team.headers()), 404)
    assert_problem(client.delete("/api/v1/robots", headers=team.headers()), 405)
