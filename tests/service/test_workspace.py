"""GET /robots/{id}/workspace: the feasible points of a grid, as the core finds them."""

from __future__ import annotations

from typing import Any

from starlette.testclient import TestClient

from cdpr import presets
from tests.service.conftest import Team, assert_problem


def test_workspace_grid_and_plot(
    client: TestClient, team: Team, make_team: Any, robot_body: dict[str, Any]
) -> None:
    from cdpr.workspace import grid_points, is_feasible

    robot = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()
    url = f"/api/v1/robots/{robot['id']}/workspace"
    grid = client.get(
        url,
        params={"nx": 6, "ny": 5, "nz": 4, "cable_model": "catenary"},
        headers=team.headers("read"),
    )
    assert grid.status_code == 200, grid.text
    body = grid.json()
    paper = presets.get("paper")
    low, high = paper.workspace_box
    points = grid_points((low, high), (6, 5, 4))
    expected = is_feasible(paper, points, cable_model="catenary")
    assert body["points"] == points.tolist() and body["feasible"] == expected.tolist()
    assert body["fraction"] == expected.mean() and 0 < body["fraction"] < 1
    image = client.get(
        url, params={"format": "png", "nx": 8, "ny": 8, "nz": 4}, headers=team.headers("read")
    )
    assert image.headers["content-type"] == "image/png"
    assert image.content.startswith(b"\x89PNG\r\n\x1a\n")
    assert_problem(
        client.get(url, params={"nx": 60, "ny": 60, "nz": 60}, headers=team.headers("read")),
        422,
        field="nz",
    )
    assert_problem(client.get(url, params={"nx": 1}, headers=team.headers("read")), 422, field="nx")
    assert_problem(client.get(url, headers=make_team().headers("read")), 404)
    boxless = {**robot_body, "name": "boxless"}
    boxless.pop("workspace_box")
    created = client.post("/api/v1/robots", json=boxless, headers=team.headers("write")).json()
    assert_problem(
        client.get(f"/api/v1/robots/{created['id']}/workspace", headers=team.headers("read")),
        422,
        field="robot_id",
    )
