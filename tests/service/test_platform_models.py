"""Surrogates of a platform robot (the `cogiro` preset) over HTTP: trained on a generated
dataset's poses (x, y, z and the angles it varies), `auto` resolving to the `sag` target, the
.fis export naming the angles, the scoring job at the effector, and the surrogate predicting
along 6-number trajectory nodes and in the ik route."""

from __future__ import annotations

import io
import zipfile
from typing import Any

import numpy as np
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr.anfis import ANFIS
from cdpr.surrogate import model_inputs
from tests.service.conftest import JobQueue, Team, assert_problem

TILTS = {"min": [-0.05, 0.0, -0.1], "max": [0.05, 0.0, 0.1]}
CORNERS = [[-1.0, -0.5, 1.5, 0.0, 0.0, 0.0], [1.0, 0.5, 2.0, 0.04, 0.0, 0.08]]


def _platform_dataset(client: TestClient, team: Team, job_queue: JobQueue) -> tuple[str, str]:
    robot = client.post("/api/v1/robots/presets/cogiro", headers=team.headers("write")).json()
    submitted = client.post(
        f"/api/v1/robots/{robot['id']}/datasets",
        json={"n_train": 120, "n_check": 30, "seed": 3, "orientation_box": TILTS},
        headers=team.headers("write"),
    )
    assert submitted.status_code == 202, submitted.text
    assert set(job_queue.run().values()) == {"succeeded"}
    return str(robot["id"]), str(submitted.json()["dataset_id"])


def _nan(column: list[Any]) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in column], dtype=float)


def test_training_scoring_and_prediction(
    client: TestClient, team: Team, job_queue: JobQueue
) -> None:
    read, write = team.headers("read"), team.headers("write")
    robot_id, dataset_id = _platform_dataset(client, team, job_queue)
    body = {
        "name": "cogiro-sag",
        "robot_id": robot_id,
        "dataset_id": dataset_id,
        "anfis": {"mfs_per_input": 2, "epochs": 3},
    }
    submitted = client.post("/api/v1/models", json=body, headers=write)
    assert submitted.status_code == 202, submitted.text
    job_queue.run()
    for job_id in (submitted.json()["job_id"], submitted.json()["scoring_job_id"]):
        job = client.get(f"/api/v1/jobs/{job_id}", headers=read).json()
        assert job["status"] == "succeeded", job
    version = client.get("/api/v1/models/cogiro-sag/versions/1", headers=read).json()
    assert version["settings"]["target"] == "sag"
    assert version["settings"]["n_train"] == 120 and len(version["metrics"]["check"]["r"]) == 8
    scored = version["metrics"]["position_error"]
    assert scored["status"] == "scored", scored
    assert scored["poses"]["n_poses"] > 0 and scored["poses"]["surrogate"]["n"] > 0

    document = client.get("/api/v1/models/cogiro-sag/versions/1/export", headers=read).json()
    assert document["input_columns"] == [0, 1, 2, 3, 5]  # pitch is held at zero
    model = ANFIS.from_dict({k: v for k, v in document.items() if k != "physics"})
    exported = client.get("/api/v1/models/cogiro-sag/versions/1/export?format=fis", headers=read)
    with zipfile.ZipFile(io.BytesIO(exported.content)) as archive:
        text = archive.read(archive.namelist()[0]).decode()
    names = [line.split("'")[1] for line in text.splitlines() if line.startswith("Name=")]
    assert names[1:6] == ["x", "y", "z", "roll", "yaw"]

    path = {"type": "waypoints", "points": CORNERS, "nodes_per_segment": 4}
    evaluated = client.post(
        f"/api/v1/robots/{robot_id}/trajectories/evaluate",
        json={"path": path, "surrogate": "cogiro-sag", "position_error": ["surrogate"]},
        headers=read,
    )
    assert evaluated.status_code == 200, evaluated.text
    got = evaluated.json()
    nodes = np.array(got["nodes"])
    assert_allclose(
        _nan(got["sag_predicted"]), model.predict(model_inputs(model, nodes)), rtol=1e-9
    )
    assert "orientation_error" in got["position_error"]["surrogate"]

    mapped = client.get(
        f"/api/v1/robots/{robot_id}/workspace",
        params={
            "quantity": "position_error",
            "model": "surrogate",
            "surrogate": "cogiro-sag",
            "nx": 3,
            "ny": 2,
            "nz": 2,
            "orientation": [0.02, 0.0, 0.05],
        },
        headers=read,
    )
    assert mapped.status_code == 200, mapped.text
    assert any(v is not None for v in mapped.json()["orientation_error"])

    solved = client.post(
        f"/api/v1/robots/{robot_id}/ik",
        json={"poses": [[0.0, 0.0, 1.5], [0.5, 0.2, 2.0]], "surrogate": "cogiro-sag"},
        headers=read,
    )
    assert solved.status_code == 200, solved.text
    at_zero = np.array([[0.0, 0.0, 1.5, 0, 0, 0], [0.5, 0.2, 2.0, 0, 0, 0]])
    assert_allclose(
        _nan(solved.json()["sag_predicted"]),
        model.predict(model_inputs(model, at_zero)),
        rtol=1e-9,
    )


def test_point_mass_targets_refused(client: TestClient, team: Team, job_queue: JobQueue) -> None:
    robot_id, dataset_id = _platform_dataset(client, team, job_queue)
    body = {"name": "hf", "robot_id": robot_id, "dataset_id": dataset_id}
    for anfis, field in (
        ({"target": "horizontal_force"}, "anfis.target"),
        ({"mfs_per_input": [2, 2, 2]}, "anfis.mfs_per_input"),
    ):
        response = client.post(
            "/api/v1/models", json={**body, "anfis": anfis}, headers=team.headers("write")
        )
        assert_problem(response, 422, field=field)
