"""Typed job parameters: a bad value is refused when the job is submitted (422 naming the
field, nothing stored), rows stored in the shapes older releases wrote still parse, and new
rows keep the stored JSON keys."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from service.datasets.params import DatasetParams
from service.db.engine import Database
from service.db.tables import Job, ModelVersion, RobotRevision
from service.jobs import repository as jobs_repository
from service.jobs.context import JobFailed
from service.kit.errors import InvalidInput
from service.kit.security import Principal
from service.models import training
from service.models.params import ScoringParams, TrainingParams
from service.models.schemas import AnfisSettings, ModelCreate
from service.trajectories.params import TrajectoryBatchParams
from tests.service.conftest import JobQueue, Team
from tests.service.test_models import insert_dataset

DATASET_ROW = {
    "dataset_id": "5d0c3f5e-8e43-4c1f-9d8a-0a1b2c3d4e5f",
    "n_train": 120,
    "n_check": 40,
    "sampling": "sobol",
    "seed": 7,
    "workspace_box": {"min": [-2.0, -2.0, 0.5], "max": [2.0, 2.0, 2.5]},
    "cable_model": "catenary",
    "tension_method": "lp",
    "statics": "decoupled",
    "target": "sag_length",
}


@pytest.fixture
def paper(client: TestClient, team: Team, database: Database) -> tuple[Principal, str]:
    robot_id = str(
        client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()["id"]
    )
    with database.read_session() as session:
        row = session.get(RobotRevision, robot_id)
        assert row is not None
        principal = Principal(team_id=row.team_id, team_name=team.name, scope="write", key_id=None)
    return principal, robot_id


def _jobs(database: Database) -> int:
    with database.read_session() as session:
        return int(session.scalar(select(func.count()).select_from(Job)) or 0)


def test_a_bad_parameter_is_refused_at_submission_naming_the_field(
    database: Database,
    job_queue: JobQueue,
    paper: tuple[Principal, str],
) -> None:
    principal, robot_id = paper
    dataset_id = insert_dataset(database, robot_id)
    # A body that skipped the request's validation: the job's parameters are validated again.
    anfis = AnfisSettings.model_construct(**{**AnfisSettings().model_dump(), "epochs": 0})
    body = ModelCreate.model_construct(
        name="bad", robot_id=robot_id, dataset_id=dataset_id, anfis=anfis, description="", tags=[]
    )
    before = _jobs(database)
    with pytest.raises(InvalidInput) as refused:
        training.submit_training(database, job_queue.settings, job_queue.enqueue, principal, body)
    assert refused.value.status == 422 and refused.value.errors is not None
    assert [entry["loc"] for entry in refused.value.errors] == [["body", "anfis", "epochs"]]
    assert "anfis.epochs" in refused.value.detail
    assert _jobs(database) == before and job_queue.pending == []


def test_build_names_every_bad_field_under_its_location() -> None:
    with pytest.raises(InvalidInput) as refused:
        DatasetParams.build(**{**DATASET_ROW, "sampling": "random", "n_train": "many"})
    assert refused.value.errors is not None
    assert sorted(entry["loc"] for entry in refused.value.errors) == [
        ["body", "n_train"],
        ["body", "sampling"],
    ]
    with pytest.raises(InvalidInput) as neither:
        ScoringParams.build(name="sag")
    assert neither.value.status == 422


def test_new_rows_keep_the_stored_keys() -> None:
    assert DatasetParams.build(**DATASET_ROW).stored() == DATASET_ROW
    assert list(DatasetParams.build(**DATASET_ROW).spec()) == list(DATASET_ROW)[1:]
    after_training = ScoringParams.build(training_job_id="t", name="sag")
    assert after_training.stored() == {"training_job_id": "t", "name": "sag"}
    again = ScoringParams.build(model_version_id="v", name="sag", version=2, force=False)
    assert again.stored() == {"model_version_id": "v", "name": "sag", "version": 2, "force": False}
    anfis = AnfisSettings(mfs_per_input=2, epochs=3)
    stored = TrainingParams.build(
        name="sag", robot_id="r", robot_name="paper", dataset_id="d", anfis=anfis
    ).stored()
    assert list(stored) == [
        "name",
        "robot_id",
        "robot_name",
        "dataset_id",
        "anfis",
        "description",
        "tags",
    ]
    assert stored["anfis"] == anfis.model_dump(mode="json")


def test_rows_of_older_releases_parse() -> None:
    # Training rows from before `anfis.target`, `description` and `tags`: they fit the sag.
    old: dict[str, Any] = {
        "name": "sag",
        "robot_id": "r",
        "robot_name": "paper",
        "dataset_id": "d",
        "anfis": {"mfs_per_input": 2, "mf_type": "gbell", "method": "hybrid", "epochs": 3},
    }
    params = TrainingParams.from_stored(old)
    assert params.anfis.target == "sag" and params.anfis.epochs == 3
    assert params.description == "" and params.tags == []
    # Without a stored target a new row still reads `auto`.
    current = TrainingParams.from_stored({**old, "anfis": {**old["anfis"], "target": "auto"}})
    assert current.anfis.target == "auto"
    assert ScoringParams.from_stored({"training_job_id": "t", "name": "sag"}).name == "sag"
    assert DatasetParams.from_stored(DATASET_ROW).workspace_box.max == [2.0, 2.0, 2.5]
    with pytest.raises(JobFailed, match="n_check"):
        DatasetParams.from_stored({key: v for key, v in DATASET_ROW.items() if key != "n_check"})


def test_a_trajectory_batch_row_round_trips() -> None:
    row = {
        "robot_id": "r",
        "request": {"paths": [{"path": {"type": "ellipse", "nodes": 8}}]},
        "surrogate": {"reference": "sag@prod", "name": "sag", "version": 3},
    }
    params = TrajectoryBatchParams.from_stored(row)
    assert params.surrogate is not None and params.surrogate.version == 3
    again = TrajectoryBatchParams.from_stored(params.stored())
    assert again == params
    assert params.stored()["request"] == params.request.model_dump(mode="json")


def test_a_training_row_stored_before_targets_trains_on_the_sag(
    database: Database, job_queue: JobQueue, paper: tuple[Principal, str]
) -> None:
    principal, robot_id = paper
    dataset_id = insert_dataset(database, robot_id)
    old = {
        "name": "older",
        "robot_id": robot_id,
        "robot_name": "paper",
        "dataset_id": dataset_id,
        "anfis": {"mfs_per_input": 2, "epochs": 2},
    }
    with database.write() as session:
        job = jobs_repository.create(
            session,
            team_id=principal.team_id,
            kind="training",
            params=old,
            submitted_by=None,
            max_attempts=1,
        )
        job_id = job.id
    job_queue.enqueue(job_id)
    assert job_queue.run() == {job_id: "succeeded"}
    with database.read_session() as session:
        version = session.scalars(select(ModelVersion).where(ModelVersion.job_id == job_id)).one()
        assert version.settings["target"] == "sag"
        assert version.description == "" and list(version.tags) == []
