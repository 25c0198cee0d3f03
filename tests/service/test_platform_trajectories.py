"""Trajectories of a platform robot (the `cogiro` preset) over HTTP: 6-number waypoints and
nodes, the orientation in the answer and the batch's CSV, the positioning error per node with
the orientation's apart; pose sizes the robot does not take are 422s naming the node."""

from __future__ import annotations

import csv
import io
from typing import Any

import numpy as np
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.trajectory import evaluate, waypoints
from tests.service.conftest import JobQueue, Team, assert_problem

EVALUATE = "/api/v1/robots/{}/trajectories/evaluate"
CORNERS = [[-1.0, -0.5, 1.5, 0.0, 0.0, 0.0], [1.0, 0.5, 2.0, 0.05, -0.04, 0.2]]


def _robot(client: TestClient, team: Team, preset: str = "cogiro") -> str:
    response = client.post(f"/api/v1/robots/presets/{preset}", headers=team.headers("write"))
    assert response.status_code == 201, response.text
    return str(response.json()["id"])


def _array(column: list[Any]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in column], dtype=float)


def test_six_number_waypoints(client: TestClient, team: Team) -> None:
    robot_id = _robot(client, team)
    body = {
        "path": {"type": "waypoints", "points": CORNERS, "nodes_per_segment": 5},
        "position_error": ["straight"],
    }
    answer = client.post(EVALUATE.format(robot_id), json=body, headers=team.headers("read"))
    assert answer.status_code == 200, answer.text
    got = answer.json()
    path = waypoints(np.array(CORNERS), nodes_per_segment=5)
    expected = evaluate(presets.get("cogiro"), path, position_error=("straight",))
    assert_allclose(np.array(got["nodes"]), path.nodes, rtol=1e-12)
    assert np.array(got["nodes"]).shape == (6, 6) and got["nodes"][-1][3:] == CORNERS[1][3:]
    assert got["status"] == np.asarray(expected.ik.status).tolist()
    assert all(status == "ok" for status in got["status"])
    errors = got["position_error"]["straight"]
    positioning = expected.positioning
    assert positioning is not None
    assert_allclose(_array(errors["position_error"]), positioning.error["straight"], rtol=1e-9)
    turned = positioning.orientation_error["straight"]
    assert_allclose(_array(errors["orientation_error"]), turned, rtol=1e-9)
    assert np.all(np.isfinite(turned)) and np.all(turned > 0)
    assert np.array(errors["reached"]).shape == (6, 6)
    image = client.post(
        EVALUATE.format(robot_id),
        json=body,
        params={"format": "png", "plot": "position_error"},
        headers=team.headers("read"),
    )
    assert image.status_code == 200 and image.content.startswith(b"\x89PNG\r\n\x1a\n")


def test_positions_of_a_platform_are_at_zero_orientation(client: TestClient, team: Team) -> None:
    robot_id = _robot(client, team)
    body = {"path": {"type": "nodes", "nodes": [[0, 0, 1.5], [0.5, 0, 1.5]]}}
    got = client.post(EVALUATE.format(robot_id), json=body, headers=team.headers("read")).json()
    assert got["nodes"] == [[0, 0, 1.5, 0, 0, 0], [0.5, 0, 1.5, 0, 0, 0]]
    six = {"path": {"type": "nodes", "nodes": [[0, 0, 1.5, 0, 0, 0], [0.5, 0, 1.5, 0, 0, 0]]}}
    same = client.post(EVALUATE.format(robot_id), json=six, headers=team.headers("read")).json()
    assert same["cable_length"] == got["cable_length"]


def test_pose_sizes_refused(client: TestClient, team: Team) -> None:
    read = team.headers("read")
    cogiro, paper = _robot(client, team), _robot(client, team, "paper")
    mixed = {"path": {"type": "nodes", "nodes": [[0, 0, 1.5, 0, 0, 0], [0.5, 0, 1.5]]}}
    assert_problem(
        client.post(EVALUATE.format(cogiro), json=mixed, headers=read), 422, field="path.nodes[1]"
    )
    six = {"path": {"type": "waypoints", "points": CORNERS, "step": 0.5}}
    assert_problem(
        client.post(EVALUATE.format(paper), json=six, headers=read), 422, field="path.points[0]"
    )
    four = {"path": {"type": "nodes", "nodes": [[0, 0, 1.5, 0]]}}
    response = client.post(EVALUATE.format(cogiro), json=four, headers=read)
    assert_problem(response, 422)
    assert "got 4" in response.text and "path.nodes" in response.json()["detail"]


def test_batch_of_platform_paths(client: TestClient, team: Team, job_queue: JobQueue) -> None:
    robot_id = _robot(client, team)
    submitted = client.post(
        f"/api/v1/robots/{robot_id}/trajectories/batches",
        json={
            "paths": [
                {"path": {"type": "waypoints", "points": CORNERS, "nodes_per_segment": 3}},
                {"path": {"type": "nodes", "nodes": [[0, 0, 1.5]]}},
            ],
            "position_error": ["decoupled"],
        },
        headers=team.headers("write"),
    )
    assert submitted.status_code == 202, submitted.text
    job_id = submitted.json()["job_id"]
    assert job_queue.run() == {job_id: "succeeded"}
    result = client.get(f"/api/v1/jobs/{job_id}", headers=team.headers("read")).json()["result"]
    text = client.get(result["artifacts"]["results.csv"], headers=team.headers("read")).text
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 5
    assert {"roll", "pitch", "yaw", "orientation_error_decoupled"} <= set(rows[0])
    assert float(rows[3]["yaw"]) == CORNERS[1][5] and float(rows[4]["yaw"]) == 0.0
    assert all(row["orientation_error_decoupled"] != "" for row in rows)
    bad = client.post(
        f"/api/v1/robots/{_robot(client, team, 'paper')}/trajectories/batches",
        json={"paths": [{"path": {"type": "nodes", "nodes": [CORNERS[0]]}}]},
        headers=team.headers("write"),
    )
    assert_problem(bad, 422, field="paths[0].path.nodes[0]")
