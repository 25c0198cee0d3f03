"""Trajectory batches: many paths in one job, results stored as the job's CSV/JSON artifacts."""

from __future__ import annotations

import csv
import io
from typing import Any

import numpy as np
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from tests.service.conftest import JobQueue, Team, assert_problem
from tests.service.test_robot_checks import RIG

PATHS: list[dict[str, Any]] = [
    {"name": "closed curve", "path": {"type": "ellipse", "nodes": 40}},
    {"path": {"type": "table_ii", "step": 0.5}, "timing": {"speed": 0.5}},
    # The second node lies outside the workspace box: flagged, not dropped.
    {
        "name": "with an outsider",
        "path": {"type": "nodes", "nodes": [[0, 0, 1], [0, 0, 3.9], [1, 1, 1]]},
    },
]


def _robot(client: TestClient, team: Team) -> str:
    response = client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    return str(response.json()["id"])


def test_a_batch_job_stores_every_node_as_csv_and_json(
    client: TestClient, team: Team, job_queue: JobQueue
) -> None:
    robot_id = _robot(client, team)
    submitted = client.post(
        f"/api/v1/robots/{robot_id}/trajectories/batches",
        json={"paths": PATHS, "tension_method": "lp"},
        headers=team.headers("write"),
    )
    assert submitted.status_code == 202, submitted.text
    job_id = submitted.json()["job_id"]
    queued = client.get(f"/api/v1/jobs/{job_id}", headers=team.headers("read")).json()
    assert queued["status"] == "queued" and queued["kind"] == "trajectory_batch"
    assert job_queue.run() == {job_id: "succeeded"}

    job = client.get(f"/api/v1/jobs/{job_id}", headers=team.headers("read")).json()
    result = job["result"]
    assert job["progress"]["fraction"] == 1.0 and job["progress"]["paths_done"] == 3
    assert [s["name"] for s in result["summaries"]] == [
        "closed curve",
        "path-1",
        "with an outsider",
    ]
    singles = [
        client.post(
            f"/api/v1/robots/{robot_id}/trajectories/evaluate",
            json={key: value for key, value in item.items() if key != "name"},
            headers=team.headers("read"),
        ).json()
        for item in PATHS
    ]
    assert result["nodes"] == sum(single["n_nodes"] for single in singles)
    for summary, single in zip(result["summaries"], singles, strict=True):
        assert summary["n_nodes"] == single["n_nodes"]
        assert summary["summary"] == single["summary"]
    assert result["summaries"][2]["summary"]["nodes_outside_workspace"] == [1]

    listed = client.get(f"/api/v1/jobs/{job_id}/artifacts", headers=team.headers("read"))
    assert {item["name"] for item in listed.json()["items"]} == {"results.csv", "results.json"}
    text = client.get(result["artifacts"]["results.csv"], headers=team.headers("read"))
    assert text.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(text.text)))
    assert len(rows) == result["nodes"]
    for index, single in enumerate(singles):
        mine = [row for row in rows if row["path"] == str(index)]
        sag = np.array(
            [
                [
                    float(row[f"sag_length_{c}"]) if row[f"sag_length_{c}"] else np.nan
                    for c in range(1, 5)
                ]
                for row in mine
            ]
        )
        expected = np.array(
            [[np.nan if v is None else v for v in row] for row in single["sag_length"]]
        )
        assert_allclose(sag, expected, rtol=1e-12, equal_nan=True)
        assert [row["in_workspace"] == "True" for row in mine] == single["in_workspace"]
        # The reason of every node, as a single evaluation answers it (empty where ok).
        assert [row["reason"] or None for row in mine] == single["reason"]
        assert [row["status"] for row in mine] == single["status"]
    as_json = client.get(result["artifacts"]["results.json"], headers=team.headers("read"))
    paths = as_json.json()["paths"]
    assert [path["name"] for path in paths] == ["closed curve", "path-1", "with an outsider"]
    assert paths[1]["cable_speed"] is not None and paths[0]["cable_speed"] is None
    assert paths[0]["sag_length"] == singles[0]["sag_length"]
    for path, single in zip(paths, singles, strict=True):
        assert path["reason"] == single["reason"] and path["hints"] == single["hints"]
    assert singles[2]["reason"][1] == "outside_box" and rows[-2]["reason"] == "outside_box"


def test_a_bad_path_is_refused_at_submission_naming_its_index(
    client: TestClient, team: Team, job_queue: JobQueue
) -> None:
    robot_id = _robot(client, team)
    url = f"/api/v1/robots/{robot_id}/trajectories/batches"
    bad = [PATHS[0], {"path": {"type": "waypoints", "points": [[0, 0, 1], [1, 1, 1]]}}]
    body = assert_problem(client.post(url, json={"paths": bad}, headers=team.headers("write")), 422)
    assert [error["field"] for error in body["errors"]] == ["paths[1].path.step"], body
    slow = [{"path": {"type": "table_ii"}, "timing": {"speed": 1e-310}}]
    body = assert_problem(
        client.post(url, json={"paths": slow}, headers=team.headers("write")), 422
    )
    assert [error["field"] for error in body["errors"]] == ["paths[0].timing.speed"], body
    huge = [{"path": {"type": "waypoints", "points": [[0, 0, 1], [3, 3, 1]], "step": 1e-6}}]
    assert_problem(client.post(url, json={"paths": huge}, headers=team.headers("write")), 413)
    # Each path within its own limit, but 600,000 nodes in all (of 4 cables) is too much.
    many = [{"path": {"type": "ellipse", "nodes": 200_000}}] * 3
    body = assert_problem(
        client.post(url, json={"paths": many}, headers=team.headers("write")), 413
    )
    assert "500000 nodes in all" in body["detail"] and "paths[2]" in body["detail"]
    assert_problem(
        client.post(url, json={"paths": []}, headers=team.headers("write")), 422, field="paths"
    )
    assert_problem(client.post(url, json={"paths": PATHS}, headers=team.headers("read")), 403)
    assert job_queue.pending == []


def test_artifacts_of_another_team_are_not_found(
    client: TestClient, team: Team, make_team: Any, job_queue: JobQueue
) -> None:
    robot_id = _robot(client, team)
    job_id = client.post(
        f"/api/v1/robots/{robot_id}/trajectories/batches",
        json={"paths": PATHS[:1]},
        headers=team.headers("write"),
    ).json()["job_id"]
    assert_problem(
        client.get(f"/api/v1/jobs/{job_id}/artifacts/results.csv", headers=team.headers("read")),
        404,
    )  # not yet run
    job_queue.run()
    other = make_team()
    assert_problem(
        client.get(f"/api/v1/jobs/{job_id}/artifacts/results.csv", headers=other.headers("read")),
        404,
    )
    assert_problem(
        client.get(f"/api/v1/jobs/{job_id}/artifacts/nope.csv", headers=team.headers("read")), 404
    )


def test_a_batch_says_why_a_node_is_not_ok_below_the_floor(
    client: TestClient, team: Team, job_queue: JobQueue
) -> None:
    # A declared floor at 1 m: a node under it, and a slack cable (tau_min = 10 N) that
    # would lie on the ground at (-9, 6, 2).
    rig = dict(
        RIG, name="batch-floor-rig", tension_limits=[10, 5000], workspace_box=None, floor=1.0
    )
    created = client.post("/api/v1/robots", json=rig, headers=team.headers("write"))
    assert created.status_code == 201, created.text
    nodes = [[0, 0, 5], [-9, 6, 2], [0, 0, 0.5], [30, 0, 5]]
    submitted = client.post(
        "/api/v1/robots/batch-floor-rig/trajectories/batches",
        json={"paths": [{"name": "floor", "path": {"type": "nodes", "nodes": nodes}}]},
        headers=team.headers("write"),
    )
    assert submitted.status_code == 202, submitted.text
    job_id = submitted.json()["job_id"]
    assert job_queue.run() == {job_id: "succeeded"}
    result = client.get(f"/api/v1/jobs/{job_id}", headers=team.headers("read")).json()["result"]
    text = client.get(result["artifacts"]["results.csv"], headers=team.headers("read")).text
    rows = list(csv.DictReader(io.StringIO(text)))
    assert [row["reason"] for row in rows] == [
        "",
        "cable_below_floor",
        "below_floor",
        "outside_frame",
    ]
    assert [row["status"] for row in rows] == ["ok", "infeasible", "infeasible", "infeasible"]
    assert rows[1]["cable_length_1"] == "" and rows[0]["cable_length_1"] != ""
    (path,) = client.get(result["artifacts"]["results.json"], headers=team.headers("read")).json()[
        "paths"
    ]
    assert path["reason"] == [None, "cable_below_floor", "below_floor", "outside_frame"]
    assert any("below the floor (z = 1 m, the robot's `floor`)" in hint for hint in path["hints"])
