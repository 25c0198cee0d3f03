"""Datasets of a platform robot (the `cogiro` preset) over HTTP: positions and orientations
drawn by the core sampler in an `orientation_box`, stored as 6-number poses, the CSV naming
roll, pitch and yaw; an `orientation_box` refused for a point mass or a varying grid."""

from __future__ import annotations

import csv
import io

import numpy as np
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.sampling import feasible_chunks
from tests.service.conftest import JobQueue, Team, assert_problem

GENERATE = "/api/v1/robots/{}/datasets"
TILTS = {"min": [-0.05, 0.0, -0.1], "max": [0.05, 0.0, 0.1]}


def _robot(client: TestClient, team: Team, preset: str = "cogiro") -> str:
    response = client.post(f"/api/v1/robots/presets/{preset}", headers=team.headers("write"))
    assert response.status_code == 201, response.text
    return str(response.json()["id"])


def test_generated_over_an_orientation_box(
    client: TestClient, team: Team, job_queue: JobQueue
) -> None:
    robot_id = _robot(client, team)
    body = {"n_train": 30, "n_check": 10, "seed": 7, "orientation_box": TILTS}
    submitted = client.post(GENERATE.format(robot_id), json=body, headers=team.headers("write"))
    assert submitted.status_code == 202, submitted.text
    dataset_id = submitted.json()["dataset_id"]
    assert set(job_queue.run().values()) == {"succeeded"}
    dataset = client.get(f"/api/v1/datasets/{dataset_id}", headers=team.headers("read")).json()
    assert dataset["spec"]["orientation_box"] == TILTS and dataset["spec"]["pose_size"] == 6
    assert set(dataset["summary"]["train"]["inputs"]) == {"x", "y", "z", "roll", "pitch", "yaw"}
    text = client.get(f"/api/v1/datasets/{dataset_id}/data", headers=team.headers("read")).text
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["split", "x", "y", "z", "roll", "pitch", "yaw"] + [
        f"sag_{j}" for j in range(1, 9)
    ]
    values = np.array([[float(v) for v in row[1:]] for row in rows[1:]])
    chunks = list(
        feasible_chunks(
            presets.get("cogiro"),
            40,
            sampling="uniform",
            seed=7,
            cable_model=dataset["spec"]["cable_model"],
            tension_method=dataset["spec"]["tension_method"],
            statics=dataset["spec"]["statics"],
            fields=("sag_length",),
            orientation_box=(TILTS["min"], TILTS["max"]),
        )
    )
    poses = np.concatenate([chunk.points for chunk in chunks])
    sag = np.concatenate([chunk.columns["sag_length"] for chunk in chunks])
    assert [row[0] for row in rows[1:]] == ["train"] * 30 + ["check"] * 10
    assert_allclose(values[:, :6], poses, rtol=0, atol=0)
    assert_allclose(values[:, 6:], sag, rtol=0, atol=0)
    assert np.ptp(poses[:, 3]) > 0 and np.ptp(poses[:, 5]) > 0 and np.all(poses[:, 4] == 0)


def test_orientation_box_refused(client: TestClient, team: Team) -> None:
    write = team.headers("write")
    paper = _robot(client, team, "paper")
    body = {"n_train": 10, "orientation_box": TILTS}
    assert_problem(
        client.post(GENERATE.format(paper), json=body, headers=write), 422, field="orientation_box"
    )
    cogiro = _robot(client, team)
    grid = {**body, "sampling": "grid"}
    assert_problem(
        client.post(GENERATE.format(cogiro), json=grid, headers=write), 422, field="orientation_box"
    )
    upside = {"n_train": 10, "orientation_box": {"min": [0.1, 0, 0], "max": [0, 0, 0]}}
    assert_problem(
        client.post(GENERATE.format(cogiro), json=upside, headers=write),
        422,
        field="orientation_box",
    )
    short = {"n_train": 10, "orientation_box": {"min": [0, 0], "max": [0, 0, 0]}}
    assert_problem(client.post(GENERATE.format(cogiro), json=short, headers=write), 422)
