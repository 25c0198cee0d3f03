"""GET /robots/{id}/workspace of a platform robot (the `cogiro` preset): a constant-orientation
grid and positioning map equal to the core's, the orientation's error apart from the
position's; `orientation` refused for a point mass or other than 3 angles."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.positioning import workspace_map
from cdpr.workspace import grid_points, is_feasible
from tests.service.conftest import Team, assert_problem

TILT = [0.04, -0.03, 0.08]


@pytest.fixture
def cogiro_url(client: TestClient, team: Team) -> str:
    response = client.post("/api/v1/robots/presets/cogiro", headers=team.headers("write"))
    assert response.status_code == 201, response.text
    return f"/api/v1/robots/{response.json()['id']}/workspace"


def _nan(column: list[Any]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in column], dtype=float)


def test_constant_orientation_grid(client: TestClient, team: Team, cogiro_url: str) -> None:
    robot = presets.get("cogiro")
    grid = (4, 3, 3)
    answer = client.get(
        cogiro_url,
        params={"nx": 4, "ny": 3, "nz": 3, "orientation": TILT},
        headers=team.headers("read"),
    )
    assert answer.status_code == 200, answer.text
    body = answer.json()
    points = grid_points(robot.workspace_box, grid)
    expected = is_feasible(robot, points, cable_model="straight", orientation=TILT)
    assert body["orientation"] == TILT
    assert body["points"] == points.tolist() and body["feasible"] == expected.tolist()
    level = client.get(
        cogiro_url, params={"nx": 4, "ny": 3, "nz": 3}, headers=team.headers("read")
    ).json()
    assert level["orientation"] == [0.0, 0.0, 0.0]
    assert level["feasible"] == is_feasible(robot, points, cable_model="straight").tolist()


def test_orientation_refused(client: TestClient, team: Team, cogiro_url: str) -> None:
    read = team.headers("read")
    short = client.get(cogiro_url, params={"orientation": [0.1, 0.2]}, headers=read)
    assert_problem(short, 422, field="orientation")
    paper = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()
    point_mass = client.get(
        f"/api/v1/robots/{paper['id']}/workspace", params={"orientation": [0, 0, 0]}, headers=read
    )
    assert_problem(point_mass, 422, field="orientation")
    tilted_png = client.get(cogiro_url, params={"format": "png", "orientation": TILT}, headers=read)
    assert_problem(tilted_png, 422, field="orientation")


def test_positioning_map_reports_orientation_error(
    client: TestClient, team: Team, cogiro_url: str
) -> None:
    params = {
        "quantity": "position_error",
        "model": "straight",
        "nx": 3,
        "ny": 2,
        "nz": 2,
        "orientation": TILT,
    }
    answer = client.get(cogiro_url, params=params, headers=team.headers("read"))
    assert answer.status_code == 200, answer.text
    body = answer.json()
    expected = workspace_map(
        presets.get("cogiro"), ("straight",), shape=(3, 2, 2), orientation=TILT
    )
    assert body["feasible"] == expected.feasible.tolist() and any(body["feasible"])
    assert body["points"] == expected.points[:, :3].tolist()
    assert_allclose(_nan(body["position_error"]), expected.result.error["straight"], rtol=1e-9)
    turned = expected.result.orientation_error["straight"]
    assert_allclose(_nan(body["orientation_error"]), turned, rtol=1e-9)
    assert np.nanmax(turned) > 0  # straight chords of sagging cables turn the platform too
    summary = body["summary"]
    assert {"max", "rmse", "orientation_max", "orientation_rmse"} <= set(summary)
    image = client.get(cogiro_url, params={**params, "format": "png"}, headers=team.headers("read"))
    assert image.status_code == 200, image.text
    assert image.content.startswith(b"\x89PNG\r\n\x1a\n")
