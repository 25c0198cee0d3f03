"""POST /robots/{id}/trajectories/evaluate: paths as data, flags not drops, PNG plots."""

from __future__ import annotations

import io
from typing import Any

import numpy as np
import pytest
from matplotlib.image import imread
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.trajectory import ellipse, evaluate
from tests.service.conftest import Team, assert_problem

URL = "/api/v1/robots/{}/trajectories/evaluate"


@pytest.fixture
def paper_id(client: TestClient, team: Team) -> str:
    response = client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    return str(response.json()["id"])


def _array(column) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in column], dtype=float)


def test_closed_curve_equals_the_core(client: TestClient, team: Team, paper_id: str) -> None:
    body = {
        "path": {"type": "ellipse", "center": [0, 0, 1], "radii": [2.8, 1.5], "nodes": 120},
        "tension_method": "lp",
    }
    response = client.post(URL.format(paper_id), json=body, headers=team.headers("read"))
    assert response.status_code == 200, response.text
    data = response.json()
    expected = evaluate(presets.paper(), ellipse(nodes=120))
    assert data["n_nodes"] == 120 and data["path"] == "ellipse"
    assert_allclose(np.array(data["nodes"]), expected.path.nodes, rtol=0, atol=0)
    assert_allclose(_array(data["sag_length"]), expected.ik.sag_length, rtol=0, atol=0)
    assert data["summary"]["tension_jumps"] == expected.summary["tension_jumps"]
    assert data["sag_predicted"] is None and data["error"] is None


def test_nodes_outside_are_flagged_and_timing_gives_speeds(
    client: TestClient, team: Team, paper_id: str
) -> None:
    body = {
        "path": {"type": "nodes", "nodes": [[0, 0, 1], [3.99, 3.99, 0.05], [1, 1, 1]]},
        "timing": {"speed": 0.5},
    }
    data = client.post(URL.format(paper_id), json=body, headers=team.headers("read")).json()
    assert data["in_workspace"] == [True, False, True]
    assert data["summary"]["nodes_outside_workspace"] == [1]
    assert all(v is None for v in data["sag_length"][1])
    assert len(data["time"]) == 3 and data["cable_speed"] is not None
    table = {
        "path": {"type": "table_ii", "step": 0.1},
        "timing": {"speed": 0.5, "acceleration": 0.2},
    }
    data = client.post(URL.format(paper_id), json=table, headers=team.headers("read")).json()
    assert data["nodes"][0] == [0.0, 0.0, 0.4] and data["nodes"][-1] == [0.0, 0.0, 0.4]
    assert np.all(np.diff(data["time"]) > 0)


def test_png_is_a_plot(client: TestClient, team: Team, paper_id: str) -> None:
    for plot in ("sag", "lengths", "tensions"):
        response = client.post(
            URL.format(paper_id) + f"?format=png&plot={plot}",
            json={"path": {"type": "ellipse", "nodes": 90}},
            headers=team.headers("read"),
        )
        assert response.status_code == 200
        assert response.headers["content-type"] == "image/png"
        image = imread(io.BytesIO(response.content), format="png")
        assert image.shape[0] > 100 and np.std(image[..., :3]) > 0.01


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"path": {"type": "spiral"}}, "path"),
        ({"path": {"type": "waypoints", "points": [[0, 0, 1], [1, 0, 1]]}}, "path"),
        (
            {
                "path": {
                    "type": "waypoints",
                    "points": [[0, 0, 1], [1, 0, 1]],
                    "step": 0.1,
                    "nodes_per_segment": 3,
                }
            },
            "path",
        ),
        ({"path": {"type": "ellipse", "radii": [1.0, -1.0]}}, "path.ellipse.radii[1]"),
        ({"path": {"type": "ellipse"}, "tension_method": "simplex"}, "tension_method"),
        ({"path": {"type": "nodes", "nodes": [[0, 0, 1], [1, 0, 1]], "time": [1, 0]}}, "path.time"),
    ],
)
def test_bad_paths_are_422_naming_the_field(
    client: TestClient, team: Team, paper_id: str, body: dict, field: str
) -> None:
    response = client.post(URL.format(paper_id), json=body, headers=team.headers("read"))
    problem = assert_problem(response, 422)
    fields = [e["field"] for e in problem["errors"]]
    assert any(f.startswith(field) for f in fields), fields


def test_limits_surrogate_and_isolation(
    client: TestClient, team: Team, make_team, paper_id: str
) -> None:
    too_fine = {"path": {"type": "waypoints", "points": [[0, 0, 1], [3, 0, 1]], "step": 1e-6}}
    assert_problem(
        client.post(URL.format(paper_id), json=too_fine, headers=team.headers("read")), 413
    )
    big_plot = {"path": {"type": "ellipse", "nodes": 50_000}}
    assert_problem(
        client.post(
            URL.format(paper_id) + "?format=png", json=big_plot, headers=team.headers("read")
        ),
        413,
    )
    unknown = {"path": {"type": "ellipse"}, "surrogate": "sag@production"}
    assert_problem(
        client.post(URL.format(paper_id), json=unknown, headers=team.headers("read")),
        404,
        field="surrogate",
    )
    other = make_team()
    assert_problem(
        client.post(
            URL.format(paper_id), json={"path": {"type": "ellipse"}}, headers=other.headers("read")
        ),
        404,
    )


@pytest.mark.parametrize(
    ("body", "status", "field"),
    [
        ({"path": {"type": "table_ii"}, "timing": {"speed": 1e-310}}, 422, "timing.speed"),
        (
            {"path": {"type": "table_ii"}, "timing": {"speed": 1.0, "acceleration": 1e-310}},
            422,
            "timing.speed",
        ),
        ({"path": {"type": "table_ii", "step": 1e-310}}, 413, None),
    ],
)
def test_subnormal_steps_and_rates_are_refused(
    client: TestClient, team: Team, body: dict[str, Any], status: int, field: str | None
) -> None:
    robot = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()
    response = client.post(
        f"/api/v1/robots/{robot['id']}/trajectories/evaluate",
        json=body,
        headers=team.headers("read"),
    )
    assert_problem(response, status, field=field)
