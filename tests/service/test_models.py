"""The model registry: training jobs register numbered versions with metrics and lineage;
aliases, archive, comparison, export and import, plots, surrogates in IK and trajectories."""

from __future__ import annotations

import hashlib
import importlib.metadata
import io
import json
import threading
import time
import zipfile
from functools import cache
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.anfis import ANFIS, INITS, METHODS, MF_TYPES
from cdpr.statics import inverse_kinematics
from cdpr.surrogate import clip_sag, out_of_domain
from service.db.engine import Database
from service.db.tables import Dataset, DatasetChunk, ModelVersion, RobotRevision, utc_now
from service.models import limits, schemas
from service.models.metrics import HISTOGRAM_BINS
from service.models.registry import Lineage, NewVersion, parameters_of, register_version
from tests.service.conftest import JobQueue, Team, assert_problem

FAST = {"mfs_per_input": 2, "epochs": 3}
POSES = [[0.0, 0.0, 1.0], [1.0, -0.5, 1.5], [-1.5, 1.0, 2.0], [3.99, 3.99, 0.05]]


@cache
def sag_data() -> tuple[np.ndarray, np.ndarray]:
    """Feasible positions of the paper's robot and their exact sag, (n, 3) and (n, 4) m."""
    rng = np.random.default_rng(7)
    points = rng.uniform([-2.5, -2.5, 0.5], [2.5, 2.5, 2.5], size=(400, 3))
    ik = inverse_kinematics(presets.paper(), points)
    return points[ik.ok], ik.sag_length[ik.ok]


def insert_dataset(
    database: Database,
    robot_id: str,
    *,
    n_train: int = 120,
    n_check: int = 40,
    n_cables: int = 4,
    ready: bool = True,
) -> str:
    """A ready dataset of ``robot_id`` written straight into the tables (as a job would)."""
    X, Y = sag_data()
    Y = Y[:, :n_cables]
    splits = {
        "train": (X[:n_train], Y[:n_train]),
        "check": (X[n_train : n_train + n_check], Y[n_train : n_train + n_check]),
    }
    with database.write() as session:
        robot = session.get(RobotRevision, robot_id)
        assert robot is not None
        dataset = Dataset(
            team_id=robot.team_id,
            robot_id=robot_id,
            name="test",
            source="uploaded",
            spec={},
            n_cables=n_cables,
            n_train=n_train,
            n_check=n_check,
            ready_at=utc_now() if ready else None,
        )
        session.add(dataset)
        session.flush()
        for split, (inputs, targets) in splits.items():
            session.add(
                DatasetChunk(
                    dataset_id=dataset.id,
                    split=split,
                    start=0,
                    n_rows=len(inputs),
                    inputs=np.ascontiguousarray(inputs, dtype="<f8").tobytes(),
                    targets=np.ascontiguousarray(targets, dtype="<f8").tobytes(),
                )
            )
        return dataset.id


@pytest.fixture
def paper_id(client: TestClient, team: Team) -> str:
    response = client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    return str(response.json()["id"])


@pytest.fixture
def dataset_id(database: Database, paper_id: str) -> str:
    return insert_dataset(database, paper_id)


def train(
    client: TestClient,
    team: Team,
    job_queue: JobQueue,
    *,
    name: str,
    robot_id: str,
    dataset_id: str,
    **extra: Any,
) -> dict[str, Any]:
    """Submit a training, run it; the finished job."""
    body = {"name": name, "robot_id": robot_id, "dataset_id": dataset_id, "anfis": FAST, **extra}
    response = client.post("/api/v1/models", json=body, headers=team.headers("write"))
    assert response.status_code == 202, response.text
    submitted = response.json()
    assert submitted["name"] == name and submitted["version"] is None
    job_queue.run()
    job = client.get(f"/api/v1/jobs/{submitted['job_id']}", headers=team.headers("read")).json()
    assert job["status"] == "succeeded", job
    return dict(job)


def ik(
    client: TestClient,
    team: Team,
    robot_id: str,
    surrogate: str | None,
    poses: list[list[float]] = POSES,
) -> Any:
    body: dict[str, Any] = {"poses": poses}
    if surrogate is not None:
        body["surrogate"] = surrogate
    return client.post(f"/api/v1/robots/{robot_id}/ik", json=body, headers=team.headers("read"))


def _array(column: list[Any]) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in column], dtype=float)


def test_choices_are_the_cores() -> None:
    fields = schemas.AnfisSettings.model_fields
    for name, choices in (("mf_type", MF_TYPES), ("init", INITS), ("method", METHODS)):
        assert set(fields[name].annotation.__args__) == set(choices), name  # type: ignore[union-attr]
    defaults = ANFIS().get_params()
    # `target` is the service's (what the rule base learns), not a hyper-parameter of ANFIS;
    # the service trains with Levenberg-Marquardt for 20 epochs by default (docs/api.md).
    settings = schemas.AnfisSettings().model_dump()
    assert settings.pop("target") == "auto"
    assert (settings.pop("method"), settings.pop("epochs")) == ("lm", 20)
    assert settings == {k: v for k, v in defaults.items() if k not in ("method", "epochs")}


def test_training_registers_versions_with_metrics_lineage_and_progress(
    client: TestClient, team: Team, job_queue: JobQueue, paper_id: str, dataset_id: str
) -> None:
    job = train(
        client,
        team,
        job_queue,
        name="sag",
        robot_id=paper_id,
        dataset_id=dataset_id,
        description="first",
        tags=["paper", "fast"],
    )
    assert job["result"]["name"] == "sag" and job["result"]["version"] == 1
    progress = job["progress"]
    assert progress["epoch"] == progress["epochs"] == 3 and progress["fraction"] == 1.0
    assert len(progress["train_rmse"]) == 4 and len(progress["check_rmse"]) == 4
    assert progress["train_rmse_mean"] == pytest.approx(np.mean(progress["train_rmse"]), rel=1e-12)

    version = client.get("/api/v1/models/sag/versions/1", headers=team.headers("read")).json()
    assert version["id"] == job["result"]["model_version_id"]
    assert version["source"] == "trained" and version["n_cables"] == 4
    assert version["description"] == "first" and version["tags"] == ["paper", "fast"]
    assert version["lineage"] == {
        "robot_id": paper_id,
        "dataset_id": dataset_id,
        "job_id": job["id"],
        "code_version": importlib.metadata.version("cdpr-sag"),
    }
    assert version["settings"]["mfs_per_input"] == 2 and version["settings"]["epochs_run"] == 3
    assert (version["settings"]["n_train"], version["settings"]["n_check"]) == (120, 40)
    canonical = json.dumps(version["parameters"], sort_keys=True, separators=(",", ":"))
    assert version["checksum"] == hashlib.sha256(canonical.encode()).hexdigest()
    assert "history" not in version["parameters"]
    assert np.array(version["history"]["train_rmse"]).shape == (3, 4)

    # Metrics per split and cable equal those of the stored parameters on the data.
    X, Y = sag_data()
    model = ANFIS.from_dict(version["parameters"])
    for split, rows in (("train", slice(0, 120)), ("check", slice(120, 160))):
        metrics = version["metrics"][split]
        errors = model.predict(X[rows]) - Y[rows]
        assert metrics["n"] == rows.stop - rows.start
        assert_allclose(metrics["rmse"], np.sqrt(np.mean(errors**2, axis=0)), rtol=1e-12, atol=0)
        assert_allclose(metrics["max_abs_error"], np.abs(errors).max(axis=0), rtol=1e-12, atol=0)
        assert len(metrics["mae"]) == len(metrics["r"]) == 4
        assert all(0.5 < r <= 1 for r in metrics["r"])
        histogram = metrics["histogram"]
        assert len(histogram["edges"]) == HISTOGRAM_BINS + 1
        assert [sum(c) for c in histogram["counts"]] == [metrics["n"]] * 4

    second = train(client, team, job_queue, name="sag", robot_id=paper_id, dataset_id=dataset_id)
    assert second["result"]["version"] == 2
    listed = client.get("/api/v1/models", headers=team.headers("read")).json()
    assert listed["total"] == 1
    assert listed["items"][0] | {"created_at": None} == {
        "name": "sag",
        "robot_name": "paper",
        "description": "",
        "created_at": None,
        "latest_version": 2,
        "n_versions": 2,
        "aliases": {},
        "forced_aliases": {},
    }
    versions = client.get("/api/v1/models/sag/versions", headers=team.headers("read")).json()
    assert [v["version"] for v in versions["items"]] == [1, 2]
    assert "parameters" not in versions["items"][0]


def test_aliases_set_move_delete_and_the_surrogate_follows(
    client: TestClient, team: Team, job_queue: JobQueue, paper_id: str, dataset_id: str
) -> None:
    for seed in (1, 2):
        train(
            client,
            team,
            job_queue,
            name="sag",
            robot_id=paper_id,
            dataset_id=dataset_id,
            anfis={**FAST, "init": "fcm", "seed": seed},
        )
    url = "/api/v1/models/sag/aliases/production"
    write = team.headers("write")
    first = client.put(url, json={"version": 1, "force": True}, headers=write)
    assert first.status_code == 200, first.text
    # Forced: a model this small is worse than straight cables at the effector (its gate).
    assert first.json() | {"gate": None, "forced": None} == {
        "name": "sag",
        "alias": "production",
        "version": 1,
        "previous_version": None,
        "gate": None,
        "scored": True,
        "forced": None,
    }
    by_alias = ik(client, team, paper_id, "sag@production").json()
    by_number = ik(client, team, paper_id, "sag/1").json()
    assert by_alias["sag_predicted"] == by_number["sag_predicted"]

    moved = client.put(url, json={"version": 2, "force": True}, headers=write).json()
    assert moved["previous_version"] == 1 and moved["version"] == 2
    after = ik(client, team, paper_id, "sag@production").json()
    assert after["sag_predicted"] == ik(client, team, paper_id, "sag/2").json()["sag_predicted"]
    assert after["sag_predicted"] != by_alias["sag_predicted"]
    model = client.get("/api/v1/models/sag", headers=team.headers("read")).json()
    assert model["aliases"] == {"production": 2}
    detail = client.get("/api/v1/models/sag/versions/2", headers=team.headers("read")).json()
    assert detail["aliases"] == ["production"]

    assert_problem(client.put(url, json={"version": 7, "force": True}, headers=write), 404)
    assert_problem(
        client.put(
            "/api/v1/models/sag/aliases/1abc", json={"version": 1, "force": True}, headers=write
        ),
        422,
        field="alias",
    )
    assert_problem(
        client.put(url, json={"version": 1, "force": True}, headers=team.headers("read")), 403
    )
    assert client.delete(url, headers=write).status_code == 204
    assert_problem(client.delete(url, headers=write), 404)
    assert_problem(ik(client, team, paper_id, "sag@production"), 404, field="surrogate")


def test_archive_semantics(
    client: TestClient, team: Team, job_queue: JobQueue, paper_id: str, dataset_id: str
) -> None:
    for _ in range(2):
        train(client, team, job_queue, name="sag", robot_id=paper_id, dataset_id=dataset_id)
    write, read = team.headers("write"), team.headers("read")
    client.put(
        "/api/v1/models/sag/aliases/staging", json={"version": 2, "force": True}, headers=write
    )
    # An alias points at version 2: archiving it is refused until the alias moves.
    problem = assert_problem(
        client.post("/api/v1/models/sag/versions/2/archive", headers=write), 409
    )
    assert "staging" in problem["detail"]
    client.put(
        "/api/v1/models/sag/aliases/staging", json={"version": 1, "force": True}, headers=write
    )
    archived = client.post("/api/v1/models/sag/versions/2/archive", headers=write)
    assert archived.status_code == 200 and archived.json()["archived"] is True
    assert archived.json()["archived_at"] is not None
    # No alias may point at it; it is not the latest; it still resolves by number.
    assert_problem(
        client.put(
            "/api/v1/models/sag/aliases/staging", json={"version": 2, "force": True}, headers=write
        ),
        409,
    )
    model = client.get("/api/v1/models/sag", headers=read).json()
    assert model["latest_version"] == 1 and model["n_versions"] == 2
    listed = client.get("/api/v1/models/sag/versions", headers=read).json()
    assert [v["version"] for v in listed["items"]] == [1] and listed["total"] == 1
    everything = client.get(
        "/api/v1/models/sag/versions?include_archived=true", headers=read
    ).json()
    assert [v["version"] for v in everything["items"]] == [1, 2]
    bare = ik(client, team, paper_id, "sag").json()["sag_predicted"]
    assert bare == ik(client, team, paper_id, "sag/1").json()["sag_predicted"]
    assert ik(client, team, paper_id, "sag/2").status_code == 200
    assert client.get("/api/v1/models/sag/versions/2", headers=read).json()["archived"] is True

    restored = client.post("/api/v1/models/sag/versions/2/unarchive", headers=write).json()
    assert restored["archived"] is False and restored["archived_at"] is None
    assert client.get("/api/v1/models/sag", headers=read).json()["latest_version"] == 2
    # Only version 1 left live, archived: a bare name then resolves to nothing.
    client.delete("/api/v1/models/sag/aliases/staging", headers=write)
    for number in (1, 2):
        client.post(f"/api/v1/models/sag/versions/{number}/archive", headers=write)
    assert_problem(ik(client, team, paper_id, "sag"), 404, field="surrogate")


def test_update_description_and_tags(
    client: TestClient, team: Team, job_queue: JobQueue, paper_id: str, dataset_id: str
) -> None:
    train(client, team, job_queue, name="sag", robot_id=paper_id, dataset_id=dataset_id, tags=["a"])
    write = team.headers("write")
    url = "/api/v1/models/sag/versions/1"
    changed = client.patch(url, json={"description": "kept"}, headers=write).json()
    assert changed["description"] == "kept" and changed["tags"] == ["a"]
    changed = client.patch(url, json={"tags": ["b", "c", "b"]}, headers=write).json()
    assert changed["description"] == "kept" and changed["tags"] == ["b", "c"]
    assert_problem(
        client.patch(url, json={"tags": ["bad\ttag"]}, headers=write), 422, field="tags[0]"
    )
    assert_problem(
        client.patch(url, json={"description": "nul\u0000"}, headers=write),
        422,
        field="description",
    )
    assert_problem(
        client.patch(url, json={"parameters": {}}, headers=write), 422, field="parameters"
    )
    model = client.patch(
        "/api/v1/models/sag", json={"description": "the paper's sag"}, headers=write
    ).json()
    assert model["description"] == "the paper's sag"


def test_compare_side_by_side(
    client: TestClient, team: Team, job_queue: JobQueue, paper_id: str, dataset_id: str
) -> None:
    train(client, team, job_queue, name="sag", robot_id=paper_id, dataset_id=dataset_id)
    train(
        client,
        team,
        job_queue,
        name="sag",
        robot_id=paper_id,
        dataset_id=dataset_id,
        anfis={"mfs_per_input": 3, "epochs": 2},
    )
    read = team.headers("read")
    answer = client.get("/api/v1/models/sag/compare?versions=2,1", headers=read)
    assert answer.status_code == 200, answer.text
    data = answer.json()
    assert data["versions"] == [2, 1] and data["source"] == ["trained", "trained"]
    assert [s["mfs_per_input"] for s in data["settings"]] == [3, 2]
    for number, index in ((2, 0), (1, 1)):
        version = client.get(f"/api/v1/models/sag/versions/{number}", headers=read).json()
        for split in ("train", "check"):
            for measure in ("rmse", "mae", "max_abs_error", "r"):
                assert data["metrics"][split][measure][index] == version["metrics"][split][measure]
                assert data["mean"][split][measure][index] == pytest.approx(
                    np.mean(version["metrics"][split][measure]), rel=1e-12
                )
    assert_problem(client.get("/api/v1/models/sag/compare?versions=1,5", headers=read), 404)
    assert_problem(
        client.get("/api/v1/models/sag/compare?versions=1", headers=read), 422, field="versions"
    )


def test_export_then_import_predicts_identically(
    client: TestClient, team: Team, job_queue: JobQueue, paper_id: str, dataset_id: str
) -> None:
    train(
        client,
        team,
        job_queue,
        name="sag",
        robot_id=paper_id,
        dataset_id=dataset_id,
        anfis={"mfs_per_input": [2, 3, 2], "mf_type": "gauss", "epochs": 3},
    )
    read, write = team.headers("read"), team.headers("write")
    exported = client.get("/api/v1/models/sag/versions/1/export?format=fis", headers=read)
    assert exported.status_code == 200
    assert exported.headers["content-type"] == "application/zip"
    with zipfile.ZipFile(io.BytesIO(exported.content)) as archive:
        names = archive.namelist()
        texts = {name: archive.read(name).decode() for name in names}
    assert names == [f"sag_v1_out{i}.fis" for i in range(1, 5)]
    assert all("Type='sugeno'" in text and "gaussmf" in text for text in texts.values())

    imported = client.post(
        "/api/v1/models/from-matlab/versions/import",
        files=[("files", ("sag-fis.zip", exported.content, "application/zip"))],
        data={"robot_id": paper_id, "description": "round trip", "dataset_id": dataset_id},
        headers=write,
    )
    assert imported.status_code == 201, imported.text
    version = imported.json()
    assert version["version"] == 1 and version["source"] == "imported"
    assert version["lineage"]["job_id"] is None and version["history"] is None
    assert version["settings"]["files"] == names and version["n_cables"] == 4
    trained = client.get("/api/v1/models/sag/versions/1", headers=read).json()
    assert version["metrics"]["check"]["rmse"] == trained["metrics"]["check"]["rmse"]

    poses = sag_data()[0][:50].tolist()
    original = ik(client, team, paper_id, "sag/1", poses).json()
    again = ik(client, team, paper_id, "from-matlab/1", poses).json()
    assert_allclose(
        _array(again["sag_predicted"]), _array(original["sag_predicted"]), rtol=0, atol=0
    )
    assert again["cable_length_predicted"] == original["cable_length_predicted"]

    # Loose files (in any upload order) work as well as a zip: the names give the order.
    loose = [("files", (name, texts[name].encode(), "text/plain")) for name in reversed(names)]
    second = client.post(
        "/api/v1/models/from-matlab/versions/import",
        files=loose,
        data={"robot_id": "paper"},
        headers=write,
    )
    assert second.status_code == 201, second.text
    assert second.json()["version"] == 2
    # No dataset: no split metrics; scored at the effector on a grid of the robot's box.
    assert set(second.json()["metrics"]) == {"position_error"}
    assert second.json()["metrics"]["position_error"]["poses_source"] == "workspace_grid"
    assert second.json()["checksum"] == version["checksum"]

    as_json = client.get("/api/v1/models/sag/versions/1/export?format=json", headers=read)
    assert as_json.status_code == 200 and "attachment" in as_json.headers["content-disposition"]
    rebuilt = ANFIS.from_dict(as_json.json())
    served = _array(original["sag_predicted"])
    ok = np.isfinite(served).all(axis=1)
    # The served sag is the model's, clipped at zero for the inextensible cables.
    expected, _ = clip_sag(rebuilt.predict(np.array(poses)), presets.paper())
    assert_allclose(expected[ok], served[ok], rtol=0, atol=0)


def test_import_rejects_bad_files(
    client: TestClient, team: Team, job_queue: JobQueue, paper_id: str, dataset_id: str
) -> None:
    train(client, team, job_queue, name="sag", robot_id=paper_id, dataset_id=dataset_id)
    exported = client.get(
        "/api/v1/models/sag/versions/1/export?format=fis", headers=team.headers("read")
    ).content
    with zipfile.ZipFile(io.BytesIO(exported)) as archive:
        first = archive.read(archive.namelist()[0])
    url = "/api/v1/models/imp/versions/import"
    write = team.headers("write")
    cases = [
        [("files", ("a.fis", b"not a fis file", "text/plain"))],
        [("files", ("a.fis", b"\xff\xfe\x00bad", "text/plain"))],
        [("files", ("a.zip", b"PK\x03\x04 broken", "application/zip"))],
        [("files", ("one.fis", first, "text/plain"))],  # 1 output for a robot of 4 cables
    ]
    for files in cases:
        assert_problem(
            client.post(url, files=files, data={"robot_id": paper_id}, headers=write),
            422,
            field="files",
        )
    assert_problem(
        client.post(url, files=cases[3], data={"robot_id": "nobody"}, headers=write), 404
    )
    assert_problem(client.post(url, data={"robot_id": paper_id}, headers=write), 422, field="files")
    assert client.get("/api/v1/models/imp", headers=team.headers("read")).status_code == 404


def test_plots_are_png(
    client: TestClient, team: Team, job_queue: JobQueue, paper_id: str, dataset_id: str
) -> None:
    train(client, team, job_queue, name="sag", robot_id=paper_id, dataset_id=dataset_id)
    read = team.headers("read")
    base = "/api/v1/models/sag/versions/1/plots"
    for query in (
        "training_curves",
        "training_curves?cable=2",
        "error_histogram",
        "error_histogram?split=train&cable=4",
        "response_surface",
        "response_surface?cable=3&z=1.5",
    ):
        response = client.get(f"{base}/{query}", headers=read)
        assert response.status_code == 200, (query, response.text)
        assert response.headers["content-type"] == "image/png"
        assert response.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert_problem(client.get(f"{base}/training_curves?cable=5", headers=read), 422, field="cable")
    assert_problem(client.get(f"{base}/scatter", headers=read), 422, field="kind")
    assert_problem(
        client.get("/api/v1/models/sag/versions/3/plots/training_curves", headers=read), 404
    )


def test_surrogate_in_ik_and_trajectories(
    client: TestClient,
    team: Team,
    job_queue: JobQueue,
    paper_id: str,
    dataset_id: str,
    robot_body: dict[str, Any],
) -> None:
    train(client, team, job_queue, name="sag", robot_id=paper_id, dataset_id=dataset_id)
    version = client.get("/api/v1/models/sag/versions/1", headers=team.headers("read")).json()
    model = ANFIS.from_dict(version["parameters"])
    answer = ik(client, team, paper_id, "sag/1").json()
    exact = inverse_kinematics(presets.paper(), np.array(POSES))
    # The model's sag, clipped at zero (the paper's cables are inextensible).
    predicted = np.where(exact.ok[:, None], np.maximum(model.predict(np.array(POSES)), 0.0), np.nan)
    assert_allclose(_array(answer["sag_predicted"]), predicted, rtol=0, atol=0, equal_nan=True)
    assert_allclose(
        _array(answer["cable_length_predicted"]),
        exact.chord_length + predicted,
        rtol=0,
        atol=0,
        equal_nan=True,
    )
    assert answer["status"][-1] != "ok" and answer["sag_predicted"][-1] == [None] * 4
    # Without a surrogate nothing changes; `fields` chooses among the predicted columns too.
    plain = ik(client, team, paper_id, None).json()
    assert "sag_predicted" not in plain and plain["sag_length"] == answer["sag_length"]
    only = client.post(
        f"/api/v1/robots/{paper_id}/ik",
        headers=team.headers("read"),
        json={"poses": POSES, "surrogate": "sag/1", "fields": ["cable_length_predicted"]},
    ).json()
    assert set(only) >= {"cable_length_predicted", "status"} and "sag_predicted" not in only

    body = {"path": {"type": "ellipse", "nodes": 40}, "surrogate": "sag/1"}
    trajectory = client.post(
        f"/api/v1/robots/{paper_id}/trajectories/evaluate", json=body, headers=team.headers("read")
    )
    assert trajectory.status_code == 200, trajectory.text
    data = trajectory.json()
    nodes = np.array(data["nodes"])
    along = np.maximum(model.predict(nodes), 0.0)  # clipped at zero, as in `ik`
    assert_allclose(_array(data["sag_predicted"]), along, rtol=0, atol=0)
    assert_allclose(_array(data["error"]), along - _array(data["sag_length"]), rtol=0, atol=0)
    assert data["summary"]["rmse"] > 0 and data["cable_length_predicted"] is not None
    outside = out_of_domain(model, nodes)  # the model's own training box
    assert data["out_of_domain"] == outside.tolist()
    assert data["summary"]["nodes_out_of_domain"] == np.flatnonzero(outside).tolist()

    # A model of another robot name, or a revision with another number of cables: 422.
    other = client.post("/api/v1/robots", json=robot_body, headers=team.headers("write")).json()
    assert_problem(ik(client, team, other["id"], "sag/1"), 422, field="surrogate")
    five = {
        **robot_body,
        "name": "paper",
        "anchors": [[4, 4, 4], [-4, 4, 4], [-4, -4, 4], [4, -4, 4], [0, 0, 4.5]],
    }
    revision = client.post("/api/v1/robots", json=five, headers=team.headers("write")).json()
    assert revision["revision"] == 2
    assert_problem(ik(client, team, revision["id"], "sag/1", [[0, 0, 1]]), 422, field="surrogate")
    assert_problem(ik(client, team, paper_id, "sag/9"), 404, field="surrogate")
    assert_problem(ik(client, team, paper_id, "nothing@production"), 404, field="surrogate")


def test_another_team_sees_nothing(
    client: TestClient,
    team: Team,
    make_team: Any,
    job_queue: JobQueue,
    paper_id: str,
    dataset_id: str,
) -> None:
    train(client, team, job_queue, name="sag", robot_id=paper_id, dataset_id=dataset_id)
    client.put(
        "/api/v1/models/sag/aliases/production",
        json={"version": 1, "force": True},
        headers=team.headers("write"),
    )
    other = make_team()
    read, write = other.headers("read"), other.headers("write")
    for url in (
        "/api/v1/models/sag",
        "/api/v1/models/sag/versions",
        "/api/v1/models/sag/versions/1",
        "/api/v1/models/sag/versions/1/export",
        "/api/v1/models/sag/versions/1/plots/training_curves",
        "/api/v1/models/sag/compare?versions=1,2",
    ):
        assert_problem(client.get(url, headers=read), 404)
    assert client.get("/api/v1/models", headers=read).json()["total"] == 0
    assert_problem(
        client.put(
            "/api/v1/models/sag/aliases/production",
            json={"version": 1, "force": True},
            headers=write,
        ),
        404,
    )
    assert_problem(client.post("/api/v1/models/sag/versions/1/archive", headers=write), 404)
    own = client.post("/api/v1/robots/presets/paper", headers=write).json()["id"]
    assert_problem(ik(client, other, own, "sag@production"), 404, field="surrogate")
    # Nor can it train on the first team's dataset.
    assert_problem(
        client.post(
            "/api/v1/models",
            json={"name": "mine", "robot_id": own, "dataset_id": dataset_id, "anfis": FAST},
            headers=write,
        ),
        404,
    )


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"anfis": {"mf_type": "triangle"}}, "anfis.mf_type"),
        ({"anfis": {"mfs_per_input": 1}}, "anfis.mfs_per_input"),
        ({"anfis": {"mfs_per_input": [3, 3]}}, "anfis.mfs_per_input"),
        ({"anfis": {"epochs": 0}}, "anfis.epochs"),
        ({"anfis": {"epochs": True}}, "anfis.epochs"),
        ({"anfis": {"method": "adam"}}, "anfis.method"),
        ({"anfis": {"step_size_decrease_rate": 1.5}}, "anfis.step_size_decrease_rate"),
        ({"anfis": {"learning_rate": 0.1}}, "anfis.learning_rate"),
        ({"name": "no spaces"}, "name"),
        ({"dataset_id": "not-an-id"}, "dataset_id"),
        ({"tags": ["x"] * 33}, "tags"),
    ],
)
def test_bad_requests_are_422_naming_the_field(
    client: TestClient,
    team: Team,
    paper_id: str,
    dataset_id: str,
    change: dict[str, Any],
    field: str,
) -> None:
    body = {"name": "sag", "robot_id": paper_id, "dataset_id": dataset_id, **change}
    response = client.post("/api/v1/models", json=body, headers=team.headers("write"))
    problem = assert_problem(response, 422)
    fields = [error["field"] for error in problem["errors"]]
    assert any(
        f == field or f.startswith(field + ".") or f.startswith(field + "[") for f in fields
    ), fields


def test_dataset_and_name_must_fit_the_robot(
    client: TestClient,
    team: Team,
    database: Database,
    job_queue: JobQueue,
    paper_id: str,
    dataset_id: str,
    robot_body: dict[str, Any],
) -> None:
    write = team.headers("write")
    other = client.post("/api/v1/robots", json=robot_body, headers=write).json()["id"]
    cases = {
        # A dataset of another robot name.
        "name": insert_dataset(database, other),
        # A revision of the same name with three cables.
        "cables": insert_dataset(
            database,
            client.post(
                "/api/v1/robots",
                headers=write,
                json={
                    **robot_body,
                    "name": "paper",
                    "anchors": [[4, 4, 4], [-4, 4, 4], [0, -4, 4]],
                },
            ).json()["id"],
            n_cables=3,
        ),
    }
    for reason, bad in cases.items():
        problem = assert_problem(
            client.post(
                "/api/v1/models",
                headers=write,
                json={"name": "sag", "robot_id": paper_id, "dataset_id": bad},
            ),
            422,
            field="dataset_id",
        )
        assert ("cables" in problem["detail"]) == (reason == "cables"), problem["detail"]
    unready = insert_dataset(database, paper_id, ready=False)
    assert_problem(
        client.post(
            "/api/v1/models",
            headers=write,
            json={"name": "sag", "robot_id": paper_id, "dataset_id": unready},
        ),
        409,
    )
    assert_problem(
        client.post(
            "/api/v1/models",
            headers=write,
            json={
                "name": "sag",
                "robot_id": paper_id,
                "dataset_id": "12345678-1234-1234-1234-123456789abc",
            },
        ),
        404,
    )
    assert_problem(
        client.post(
            "/api/v1/models",
            headers=write,
            json={"name": "sag", "robot_id": "ghost", "dataset_id": dataset_id},
        ),
        404,
    )
    # The name belongs to the first robot name it was trained for.
    train(client, team, job_queue, name="sag", robot_id=paper_id, dataset_id=dataset_id)
    problem = assert_problem(
        client.post(
            "/api/v1/models",
            headers=write,
            json={"name": "sag", "robot_id": other, "dataset_id": cases["name"]},
        ),
        409,
    )
    assert "paper" in problem["detail"]


def test_cancel_a_queued_training_registers_nothing(
    client: TestClient, team: Team, job_queue: JobQueue, paper_id: str, dataset_id: str
) -> None:
    submitted = client.post(
        "/api/v1/models",
        headers=team.headers("write"),
        json={"name": "sag", "robot_id": paper_id, "dataset_id": dataset_id, "anfis": FAST},
    ).json()
    cancelled = client.post(
        f"/api/v1/jobs/{submitted['job_id']}/cancel", headers=team.headers("write")
    )
    assert cancelled.json()["status"] == "cancelled"
    scoring = submitted["scoring_job_id"]
    assert job_queue.run() == {submitted["job_id"]: "skipped", scoring: "skipped"}
    # The job that would have scored the version fails with the training it waited for.
    assert client.get(f"/api/v1/jobs/{scoring}", headers=team.headers("read")).json()["status"] in (
        "failed",
        "cancelled",
    )
    assert_problem(client.get("/api/v1/models/sag", headers=team.headers("read")), 404)


def test_cancel_a_running_training_stops_at_the_next_epoch(
    client: TestClient,
    team: Team,
    job_queue: JobQueue,
    database: Database,
    paper_id: str,
    dataset_id: str,
) -> None:
    submitted = client.post(
        "/api/v1/models",
        headers=team.headers("write"),
        json={
            "name": "sag",
            "robot_id": paper_id,
            "dataset_id": dataset_id,
            "anfis": {"mfs_per_input": 2, "epochs": 10_000},
        },
    ).json()
    job_url = f"/api/v1/jobs/{submitted['job_id']}"
    outcome: dict[str, str] = {}
    worker = threading.Thread(target=lambda: outcome.update(job_queue.run()))
    worker.start()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        job = client.get(job_url, headers=team.headers("read")).json()
        if job["status"] == "running" and (job["progress"] or {}).get("epoch", 0) >= 1:
            break
        time.sleep(0.02)
    client.post(f"{job_url}/cancel", headers=team.headers("write"))
    worker.join(timeout=30)
    assert outcome == {submitted["job_id"]: "cancelled", submitted["scoring_job_id"]: "skipped"}
    job = client.get(job_url, headers=team.headers("read")).json()
    assert job["status"] == "cancelled" and job["progress"]["epoch"] < 10_000
    with database.read_session() as session:
        assert session.query(ModelVersion).filter_by(job_id=submitted["job_id"]).count() == 0


def test_concurrent_registrations_get_versions_1_to_50(
    database: Database, client: TestClient, team: Team, paper_id: str
) -> None:
    with database.read_session() as session:
        robot = session.get(RobotRevision, paper_id)
        assert robot is not None
        team_id = robot.team_id
    X, Y = sag_data()
    parameters = parameters_of(ANFIS(mfs_per_input=2, epochs=1).fit(X[:50], Y[:50]))
    barrier = threading.Barrier(50)
    numbers: list[int] = []
    errors: list[BaseException] = []

    def register() -> None:
        try:
            barrier.wait(timeout=30)
            with database.write() as session:
                row = register_version(
                    session,
                    team_id=team_id,
                    version=NewVersion(
                        name="raced",
                        robot_name="paper",
                        source="imported",
                        parameters=parameters,
                        settings={},
                        metrics={},
                        lineage=Lineage(robot_id=paper_id),
                    ),
                )
                numbers.append(row.version)
        except BaseException as error:  # reported below
            errors.append(error)

    threads = [threading.Thread(target=register) for _ in range(50)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert not errors, errors[:3]
    assert sorted(numbers) == list(range(1, 51))
    listed = client.get(
        "/api/v1/models/raced/versions?limit=100", headers=team.headers("read")
    ).json()
    assert sorted(v["version"] for v in listed["items"]) == list(range(1, 51))


def test_trains_on_a_generated_dataset(
    client: TestClient, team: Team, job_queue: JobQueue, paper_id: str
) -> None:
    generated = client.post(
        f"/api/v1/robots/{paper_id}/datasets",
        headers=team.headers("write"),
        json={"n_train": 80, "n_check": 20, "seed": 3},
    ).json()
    job_queue.run()
    job = train(
        client, team, job_queue, name="sag", robot_id="paper", dataset_id=generated["dataset_id"]
    )
    version = client.get("/api/v1/models/sag/versions/1", headers=team.headers("read")).json()
    assert version["lineage"]["dataset_id"] == generated["dataset_id"]
    assert version["lineage"]["job_id"] == job["id"]
    assert (version["metrics"]["train"]["n"], version["metrics"]["check"]["n"]) == (80, 20)


# -- memory of a training --------------------------------------------------------------------
def declare_dataset(database: Database, robot_id: str, *, n_train: int, n_check: int) -> str:
    """A ready dataset row claiming ``n_train + n_check`` rows of 4 cables, without chunks: the
    checks at submission read only the counts."""
    with database.write() as session:
        robot = session.get(RobotRevision, robot_id)
        assert robot is not None
        dataset = Dataset(
            team_id=robot.team_id,
            robot_id=robot_id,
            name="declared",
            source="uploaded",
            spec={},
            n_cables=4,
            n_train=n_train,
            n_check=n_check,
            ready_at=utc_now(),
        )
        session.add(dataset)
        session.flush()
        return dataset.id


def submit(
    client: TestClient, team: Team, robot_id: str, dataset_id: str, anfis: dict[str, Any]
) -> Any:
    return client.post(
        "/api/v1/models",
        headers=team.headers("write"),
        json={"name": "sag", "robot_id": robot_id, "dataset_id": dataset_id, "anfis": anfis},
    )


@pytest.mark.parametrize("mfs", [10, [10, 10, 10], [10, 10, 9]])
def test_a_training_too_big_for_memory_is_422_naming_mfs_per_input(
    make_client: Any,
    client: TestClient,
    team: Team,
    database: Database,
    job_queue: JobQueue,
    paper_id: str,
    mfs: Any,
) -> None:
    # 900 or 1,000 rules need 1.2 to 1.6 GB of normal equations for 4 cables, whatever the rows
    # (fits run in blocks): refused by a limit of 1 GiB, with the estimate and the limit; no
    # job is made.
    dataset = declare_dataset(database, paper_id, n_train=16_000, n_check=4_000)
    limited = make_client(max_training_bytes=1024**3)
    problem = assert_problem(
        submit(limited, team, paper_id, dataset, {"mfs_per_input": mfs}),
        422,
        field="anfis.mfs_per_input",
    )
    rules = 900 if mfs == [10, 10, 9] else 1000
    assert f"gives {rules} rules" in problem["detail"], problem["detail"]
    assert "16,000 training + 4,000 checking rows of 4 cables" in problem["detail"]
    assert "GiB" in problem["detail"] and "CDPR_MAX_TRAINING_BYTES" in problem["detail"]
    assert f"the limit of 1.0 GiB ({1024**3:,} bytes" in problem["detail"]
    assert job_queue.pending == []


def test_the_memory_limit_is_a_setting_and_the_paper_fits_the_default(
    make_client: Any, team: Team, database: Database, job_queue: JobQueue
) -> None:
    default = make_client()
    paper = default.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()
    the_paper = declare_dataset(database, paper["id"], n_train=3998, n_check=1001)
    for anfis in (
        {"mfs_per_input": 3},
        {"mfs_per_input": 3, "method": "lm"},
        {"mfs_per_input": [4, 4, 3], "mf_type": "gauss2", "init": "fcm"},
    ):
        assert submit(default, team, paper["id"], the_paper, anfis).status_code == 202
    # 216 rules on 20,000 rows (estimated 135 MB since fits run in blocks) fit the default,
    # not 64 MiB.
    medium = declare_dataset(database, paper["id"], n_train=20_000, n_check=0)
    assert submit(default, team, paper["id"], medium, {"mfs_per_input": 6}).status_code == 202
    small = make_client(max_training_bytes=64 * 1024**2)
    problem = assert_problem(
        submit(small, team, paper["id"], medium, {"mfs_per_input": 6}),
        422,
        field="anfis.mfs_per_input",
    )
    assert "64.0 MiB" in problem["detail"]
    # A million rows of 27 rules (9.4 GB before fits ran in blocks, 230 MB now) fit the
    # default; of 1,000 rules (1.8 GB) not 1 GiB.
    million = declare_dataset(database, paper["id"], n_train=1_000_000, n_check=0)
    assert submit(default, team, paper["id"], million, {"mfs_per_input": 3}).status_code == 202
    assert submit(default, team, paper["id"], million, {"mfs_per_input": 10}).status_code == 202
    one_gib = make_client(max_training_bytes=1024**3)
    assert_problem(
        submit(one_gib, team, paper["id"], million, {"mfs_per_input": 10}),
        422,
        field="anfis.mfs_per_input",
    )
    job_queue.pending.clear()  # the declared datasets have no rows to train on


def test_a_worker_with_a_lower_limit_fails_the_job_before_fitting(
    client: TestClient,
    team: Team,
    database: Database,
    make_settings: Any,
    paper_id: str,
    dataset_id: str,
) -> None:
    submitted = submit(client, team, paper_id, dataset_id, FAST).json()
    worker = JobQueue(database, make_settings(max_training_bytes=64 * 1024))
    worker.pending.append(submitted["job_id"])
    assert worker.run() == {submitted["job_id"]: "failed"}
    job = client.get(f"/api/v1/jobs/{submitted['job_id']}", headers=team.headers("read")).json()
    assert "`anfis.mfs_per_input` = 2 gives 8 rules" in job["error"], job["error"]
    assert "64.0 KiB" in job["error"]
    assert_problem(client.get("/api/v1/models/sag", headers=team.headers("read")), 404)


@pytest.mark.parametrize(
    ("n", "mfs", "method", "mf_type", "outputs"),
    [
        (4000, 3, "hybrid", "gbell", 4),
        (4000, 3, "lm", "gauss2", 4),
        (4000, 3, "backprop", "gauss", 4),
        (2000, 6, "hybrid", "gbell", 2),
        (3000, [2, 3, 2], "lm", "gbell", 3),
    ],
)
def test_the_estimate_is_above_the_fits_traced_peak(
    n: int, mfs: Any, method: str, mf_type: str, outputs: int
) -> None:
    """numpy's allocations of the fit (tracemalloc) stay under the estimate, and not far under
    (the estimate is fitted to peak RSS, which also holds BLAS workspaces)."""
    import tracemalloc

    from service.models.memory import training_bytes

    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (n, 3))
    Y = np.sin(X @ rng.normal(size=(3, outputs)))
    tracemalloc.start()
    try:
        ANFIS(mfs_per_input=mfs, epochs=2, method=method, mf_type=mf_type).fit(X, Y)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    estimate = training_bytes(
        n_train=n, n_check=0, n_outputs=outputs, mfs_per_input=mfs, mf_type=mf_type, method=method
    )
    assert 0.4 * estimate < peak < estimate, (peak, estimate)


def test_the_error_histogram_is_drawn_from_a_bounded_seeded_sample(
    client: TestClient,
    team: Team,
    job_queue: JobQueue,
    paper_id: str,
    dataset_id: str,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A split of millions of rows was read whole and predicted inside the request; now at most
    # HISTOGRAM_ROWS rows (100,000; 50 here) of it, drawn with a fixed seed.
    from service.models import artifacts

    train(client, team, job_queue, name="sag", robot_id=paper_id, dataset_id=dataset_id)
    monkeypatch.setattr(artifacts, "HISTOGRAM_ROWS", 50, raising=False)
    predicted: list[np.ndarray] = []
    predict = ANFIS.predict

    probes = len(limits.probes([0, 0, 0], [1, 1, 1]))

    def spy(self: ANFIS, X: Any) -> Any:
        if len(X) != probes:  # not the check that the stored model predicts (limits.rebuild)
            predicted.append(np.array(X))
        return predict(self, X)

    monkeypatch.setattr(ANFIS, "predict", spy)
    url = "/api/v1/models/sag/versions/1/plots/error_histogram"
    images = [client.get(f"{url}?split=train", headers=team.headers("read")) for _ in range(2)]
    assert [image.status_code for image in images] == [200, 200]
    assert images[0].content == images[1].content
    X, _ = sag_data()
    assert [len(inputs) for inputs in predicted] == [50, 50]
    np.testing.assert_array_equal(predicted[0], predicted[1])
    rows = np.sort(
        np.random.default_rng(getattr(artifacts, "HISTOGRAM_SEED", 0)).choice(
            120, size=50, replace=False
        )
    )
    np.testing.assert_array_equal(predicted[0], X[rows])
    # A split within the bound: all of its rows (the 40 check rows, the default split).
    assert client.get(url, headers=team.headers("read")).status_code == 200
    np.testing.assert_array_equal(predicted[2], X[120:160])
