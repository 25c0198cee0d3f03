"""A model version records the physics of its dataset, and a request naming it as surrogate
uses that physics where it leaves the methods out: a surrogate of `min_norm` sag is never
silently compared with `lp` tensions (issue 13)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.statics import inverse_kinematics
from service.db.engine import Database
from tests.service.conftest import JobQueue, Team, assert_problem
from tests.service.test_models import insert_dataset

DATASET = {
    "n_train": 150,
    "n_check": 30,
    "sampling": "sobol",
    "seed": 5,
    "tension_method": "min_norm",
}
ANFIS = {"mfs_per_input": 2, "epochs": 3}
POSES = [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]]


@pytest.fixture
def trained(client: TestClient, team: Team, job_queue: JobQueue) -> dict[str, Any]:
    """Version 1 of `mn` trained on a generated `min_norm` dataset of `paper`."""
    write = team.headers("write")
    client.post("/api/v1/robots/presets/paper", headers=write)
    dataset = client.post("/api/v1/robots/paper/datasets", json=DATASET, headers=write).json()
    client.post(
        "/api/v1/models",
        headers=write,
        json={
            "name": "mn",
            "robot_id": "paper",
            "dataset_id": dataset["dataset_id"],
            "anfis": ANFIS,
        },
    )
    job_queue.run()
    return dict(dataset)


def test_a_version_records_its_datasets_physics(
    client: TestClient, team: Team, trained: dict[str, Any]
) -> None:
    read = team.headers("read")
    dataset = client.get(f"/api/v1/datasets/{trained['dataset_id']}", headers=read).json()
    assert dataset["name"] == "sobol-min_norm-150+30-seed5"
    physics = {
        "cable_model": "catenary",
        "tension_method": "min_norm",
        "statics": "decoupled",
        "sampling": "sobol",
        "robot_id": dataset["robot_id"],
        "robot_revision": 1,
    }
    assert dataset["physics"] == physics
    version = client.get("/api/v1/models/mn/versions/1", headers=read).json()
    assert version["physics"] == physics
    listed = client.get("/api/v1/models/mn/versions", headers=read).json()["items"]
    assert listed[0]["physics"] == physics and listed[0]["lineage"]["dataset_id"] == dataset["id"]


def test_ik_with_a_surrogate_uses_its_physics_and_refuses_another(
    client: TestClient, team: Team, trained: dict[str, Any]
) -> None:
    read = team.headers("read")
    answer = client.post(
        "/api/v1/robots/paper/ik", headers=read, json={"poses": POSES, "surrogate": "mn"}
    )
    assert answer.status_code == 200, answer.text
    body = answer.json()
    assert body["tension_method"] == "min_norm"
    exact = inverse_kinematics(presets.paper(), np.array(POSES), tension_method="min_norm")
    assert_allclose(body["tension_effector"], exact.tension_effector, rtol=0, atol=0)

    problem = assert_problem(
        client.post(
            "/api/v1/robots/paper/ik",
            headers=read,
            json={"poses": POSES, "surrogate": "mn", "tension_method": "lp"},
        ),
        422,
        field="tension_method",
    )
    assert "'lp'" in problem["detail"] and "'min_norm'" in problem["detail"]
    assert problem["errors"][0]["type"] == "physics_mismatch"
    # The default value, given explicitly, is a choice too.
    assert_problem(
        client.post(
            "/api/v1/robots/paper/ik",
            headers=read,
            json={"poses": POSES, "surrogate": "mn", "tension_method": "lp", "statics": "coupled"},
        ),
        422,
        field="tension_method",
    )
    # Setting the surrogate's own value, or opting in, is accepted.
    same = client.post(
        "/api/v1/robots/paper/ik",
        headers=read,
        json={"poses": POSES, "surrogate": "mn", "tension_method": "min_norm"},
    )
    assert same.status_code == 200
    opted = client.post(
        "/api/v1/robots/paper/ik",
        headers=read,
        json={
            "poses": POSES,
            "surrogate": "mn",
            "tension_method": "lp",
            "allow_physics_mismatch": True,
        },
    )
    assert opted.status_code == 200 and opted.json()["tension_method"] == "lp"
    # Without a surrogate nothing changes.
    plain = client.post("/api/v1/robots/paper/ik", headers=read, json={"poses": POSES})
    assert plain.json()["tension_method"] == "lp"


def test_trajectories_single_and_batch_use_the_surrogates_physics(
    client: TestClient, team: Team, job_queue: JobQueue, trained: dict[str, Any]
) -> None:
    read, write = team.headers("read"), team.headers("write")
    path = {"type": "ellipse", "nodes": 24}
    answer = client.post(
        "/api/v1/robots/paper/trajectories/evaluate",
        headers=read,
        json={"path": path, "surrogate": "mn"},
    )
    assert answer.status_code == 200 and answer.json()["tension_method"] == "min_norm"
    assert_problem(
        client.post(
            "/api/v1/robots/paper/trajectories/evaluate",
            headers=read,
            json={"path": path, "surrogate": "mn", "tension_method": "lp"},
        ),
        422,
        field="tension_method",
    )
    assert_problem(
        client.post(
            "/api/v1/robots/paper/trajectories/batches",
            headers=write,
            json={"paths": [{"path": path}], "surrogate": "mn", "tension_method": "closed_form"},
        ),
        422,
        field="tension_method",
    )
    submitted = client.post(
        "/api/v1/robots/paper/trajectories/batches",
        headers=write,
        json={"paths": [{"path": path}], "surrogate": "mn"},
    ).json()
    job = client.get(f"/api/v1/jobs/{submitted['job_id']}", headers=read).json()
    assert job["params"]["request"]["tension_method"] == "min_norm"
    job_queue.run()
    result = client.get(
        f"/api/v1/jobs/{submitted['job_id']}/artifacts/results.json", headers=read
    ).json()
    assert result["paths"][0]["tension_method"] == "min_norm"


def test_compare_shows_each_versions_dataset_physics_and_curves(
    client: TestClient, team: Team, job_queue: JobQueue, database: Database, trained: dict[str, Any]
) -> None:
    write = team.headers("write")
    robot_id = client.get("/api/v1/robots/paper", headers=write).json()["id"]
    uploaded = insert_dataset(database, robot_id)  # measurements: physics unknown
    client.post(
        "/api/v1/models",
        headers=write,
        json={"name": "mn", "robot_id": "paper", "dataset_id": uploaded, "anfis": ANFIS},
    )
    job_queue.run()
    compared = client.get("/api/v1/models/mn/compare?versions=1,2", headers=write).json()
    assert compared["dataset_id"] == [trained["dataset_id"], uploaded]
    assert compared["physics"][0]["tension_method"] == "min_norm"
    assert compared["physics"][1] == {
        "cable_model": None,
        "tension_method": None,
        "statics": None,
        "sampling": None,
        "robot_id": robot_id,
        "robot_revision": 1,
    }
    curves = compared["history"][0]
    assert len(curves["train_rmse_mean"]) == 3 and len(curves["check_rmse_mean"]) == 3
    assert all(1 <= epoch <= 3 for epoch in curves["best_epoch"])
    # A version of unknown physics changes no method, and refuses none.
    answer = client.post(
        "/api/v1/robots/paper/ik",
        headers=write,
        json={"poses": POSES, "surrogate": "mn/2", "tension_method": "closed_form"},
    )
    assert answer.status_code == 200 and answer.json()["tension_method"] == "closed_form"


def test_the_migration_fills_in_the_physics_of_existing_versions(tmp_path: Any) -> None:
    from sqlalchemy import text

    from service.db import migrate
    from service.db.engine import make_engine

    engine = make_engine(f"sqlite:///{tmp_path / 'old.sqlite3'}")
    migrate.upgrade(engine, "0002")
    now = "2026-01-01 00:00:00"
    rows = [
        "INSERT INTO teams (id, name, created_at) VALUES ('t', 'team', :now)",
        "INSERT INTO robots (id, team_id, name, revision, config, created_at) "
        "VALUES ('r', 't', 'paper', 2, '{}', :now)",
        "INSERT INTO datasets (id, team_id, robot_id, name, source, spec, n_cables, n_train, "
        "n_check, created_at) VALUES ('d', 't', 'r', 'old', 'generated', "
        '\'{"cable_model": "catenary", "tension_method": "min_norm", '
        '"statics": "decoupled", "sampling": "uniform"}\', 4, 10, 0, :now)',
        "INSERT INTO models (id, team_id, name, robot_name, description, created_at) "
        "VALUES ('m', 't', 'sag', 'paper', '', :now)",
        "INSERT INTO model_versions (id, model_id, version, source, robot_id, dataset_id, "
        "code_version, settings, parameters, checksum, metrics, description, tags, created_at) "
        "VALUES ('v', 'm', 1, 'trained', 'r', 'd', '0', '{}', '{}', 'x', '{}', '', '[]', :now)",
    ]
    with engine.begin() as connection:
        for statement in rows:
            connection.execute(text(statement), {"now": now})
    migrate.upgrade(engine)
    with engine.connect() as connection:
        physics = connection.execute(text("SELECT physics FROM model_versions")).scalar_one()
    engine.dispose()
    import json

    assert json.loads(physics) == {
        "cable_model": "catenary",
        "tension_method": "min_norm",
        "statics": "decoupled",
        "sampling": "uniform",
        "robot_id": "r",
        "robot_revision": 2,
    }
