"""Issue 19 items 0-2 and issue 24's registry traps: a robot revision's physics report and
default statics; every version scored at the effector; the gate on aliases (409 naming
`force`, the force recorded); ranking only within one physics; exports carry their physics."""

from __future__ import annotations

import io
import zipfile
from functools import cache
from typing import Any

import numpy as np
import pytest
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.forward import forward_kinematics
from cdpr.positioning import positioning_error
from cdpr.robot import Cable, Robot
from cdpr.statics import inverse_kinematics
from cdpr.workspace import sample_workspace
from service.db.engine import Database
from service.db.tables import Dataset, DatasetChunk, RobotRevision, utc_now
from tests.service.conftest import JobQueue, Team, assert_problem

# The heavy-cable rig of issue 19: anchors at 9 m over an 18 m x 14 m field.
HEAVY = {
    "name": "heavy-rig",
    "anchors": [[9, 7, 9], [-9, 7, 9], [-9, -7, 9], [9, -7, 9]],
    "cable": {"linear_density": 0.35},
    "tension_limits": [100, 5000],
    "end_effector_mass": 12,
}
# A tiny model of the sag itself (the seed's target): worse than straight cables on lp data.
TINY = {"target": "sag", "mfs_per_input": 2, "epochs": 3}


@cache
def paper_data(tension_method: str, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    sample = sample_workspace(
        presets.paper(), n, sampling="sobol", seed=seed, tension_method=tension_method
    )
    return sample.points, sample.ik.sag_length


def add_dataset(
    database: Database, robot_id: str, tension_method: str, *, n_train: int, n_check: int
) -> str:
    """A ready dataset of `paper`'s exact sag (decoupled statics, ``tension_method``), stored
    as a generated one so that the versions fitted on it know their physics."""
    X, Y = paper_data(tension_method, n_train, 1)
    Xc, Yc = paper_data(tension_method, n_check, 2)
    with database.write() as session:
        robot = session.get(RobotRevision, robot_id)
        assert robot is not None
        spec = {
            "cable_model": "catenary",
            "tension_method": tension_method,
            "statics": "decoupled",
            "sampling": "sobol",
        }
        dataset = Dataset(
            team_id=robot.team_id,
            robot_id=robot_id,
            name=f"paper-{tension_method}",
            source="generated",
            spec=spec,
            n_cables=4,
            n_train=n_train,
            n_check=n_check,
            ready_at=utc_now(),
        )
        session.add(dataset)
        session.flush()
        for split, (inputs, targets) in (("train", (X, Y)), ("check", (Xc, Yc))):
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


def train(
    client: TestClient, team: Team, job_queue: JobQueue, dataset_id: str, anfis: dict[str, Any]
) -> dict[str, Any]:
    submitted = client.post(
        "/api/v1/models",
        json={"name": "sag", "robot_id": "paper", "dataset_id": dataset_id, "anfis": anfis},
        headers=team.headers("write"),
    )
    assert submitted.status_code == 202, submitted.text
    scoring = submitted.json()["scoring_job_id"]
    job_queue.run()
    job = client.get(f"/api/v1/jobs/{scoring}", headers=team.headers("read")).json()
    assert job["status"] == "succeeded", job
    assert job["kind"] == "scoring" and job["depends_on"] == submitted.json()["job_id"]
    number = job["result"]["version"]
    return dict(client.get(f"/api/v1/models/sag/versions/{number}", headers=team.headers()).json())


def test_robot_report_sets_the_default_statics(client: TestClient, team: Team) -> None:
    write, read = team.headers("write"), team.headers("read")
    paper = client.post("/api/v1/robots/presets/paper", headers=write).json()
    report = paper["physics_report"]
    straight, decoupled = (report["position_error"][m] for m in ("straight", "decoupled"))
    # Measured independently on the same grid nodes: straight cables and the decoupled statics.
    robot = presets.paper()
    low, high = (
        np.array(v) for v in (report["sample"]["box"]["min"], report["sample"]["box"]["max"])
    )
    axes = [
        np.linspace(lo, hi, n)
        for lo, hi, n in zip(low, high, report["sample"]["shape"], strict=True)
    ]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    ok = inverse_kinematics(robot, grid).ok
    again = positioning_error(robot, grid[ok], ("straight", "decoupled"))
    assert report["sample"]["feasible"] == int(ok.sum())
    assert straight["max"] == pytest.approx(np.nanmax(again.error["straight"]), rel=1e-9)
    assert decoupled["max"] == pytest.approx(np.nanmax(again.error["decoupled"]), rel=1e-9)
    # `paper`: the decoupled statics is small and far below straight cables: it stays.
    assert decoupled["max"] < 2e-3 and decoupled["max"] < 0.2 * straight["max"]
    assert (paper["statics"], paper["statics_source"]) == ("decoupled", "report")
    assert report["sag"]["max"] > 0.01
    answer = client.post("/api/v1/robots/paper/ik", json={"poses": [[1, 1, 1]]}, headers=read)
    assert answer.json()["statics"] == "decoupled"

    heavy = client.post("/api/v1/robots", json=HEAVY, headers=write).json()
    assert (heavy["statics"], heavy["statics_source"]) == ("coupled", "report")
    measured = heavy["physics_report"]["position_error"]
    assert measured["decoupled"]["max"] > measured["straight"]["max"]  # worse than ignoring sag
    assert heavy["physics_report"]["sample"]["box_source"] == "anchors"
    assert client.get("/api/v1/robots/heavy-rig", headers=read).json()["statics"] == "coupled"

    # What `ik` answers by default on the heavy rig: at most a third of straight cables' error.
    poses = [[0.0, 0.0, 6.0], [2.0, 1.0, 6.5], [-3.0, 2.0, 7.0], [4.0, -3.0, 7.5]]
    default = client.post("/api/v1/robots/heavy-rig/ik", json={"poses": poses}, headers=read)
    body = default.json()
    assert body["statics"] == "coupled", body
    rig = Robot(
        name="heavy-rig",
        anchors=np.array(HEAVY["anchors"], dtype=float),
        cable=Cable(linear_density=0.35),
        tension_limits=np.array([100.0, 5000.0]),
        end_effector_mass=12.0,
    )
    solved = np.array([s == "ok" for s in body["status"]])
    assert solved.sum() >= 3, body["status"]
    points = np.array(poses)[solved]
    lengths = np.array(body["cable_length"], dtype=float)[solved]
    chords = np.array(body["chord_length"], dtype=float)[solved]
    errors = {}
    for name, paid in (("default", lengths), ("straight", chords)):
        fk = forward_kinematics(rig, paid, initial_poses=points)
        errors[name] = np.linalg.norm(fk.poses - points, axis=1)
    assert np.all(np.isfinite(errors["straight"])) and errors["straight"].max() > 0.01
    assert errors["default"].max() <= errors["straight"].max() / 3

    # A client's choice wins over the report's, and a request's over the revision's.
    chosen = client.post("/api/v1/robots", json={**HEAVY, "statics": "decoupled"}, headers=write)
    assert (chosen.json()["statics"], chosen.json()["statics_source"]) == ("decoupled", "client")
    assert chosen.json()["physics_report"]["recommended_statics"] == "coupled"
    plain = client.post("/api/v1/robots/heavy-rig/ik", json={"poses": poses[:1]}, headers=read)
    assert plain.json()["statics"] == "decoupled"
    asked = client.post(
        "/api/v1/robots/heavy-rig@1/ik",
        json={"poses": poses[:1], "statics": "decoupled"},
        headers=read,
    )
    assert asked.json()["statics"] == "decoupled"


def test_versions_are_scored_gated_and_ranked_within_their_physics(
    client: TestClient, team: Team, job_queue: JobQueue, database: Database
) -> None:
    write, read = team.headers("write"), team.headers("read")
    paper_id = client.post("/api/v1/robots/presets/paper", headers=write).json()["id"]
    smooth = add_dataset(database, paper_id, "min_norm", n_train=400, n_check=150)
    rough = add_dataset(database, paper_id, "lp", n_train=120, n_check=60)

    # v1: the default ANFIS on min_norm sag: better than straight cables at the effector.
    good = train(client, team, job_queue, smooth, {})
    score = good["metrics"]["position_error"]
    assert score["status"] == "scored" and score["poses_source"] == "check_split"
    assert score["exact"] == {
        "cable_model": "catenary",
        "tension_method": "min_norm",
        "statics": "decoupled",
    }
    assert set(score["paths"]) == {"closed_curve", "table_ii"}
    poses = score["poses"]
    assert poses["n_poses"] == 150 and poses["straight"]["n"] == 150
    # Straight cables' error on the check split, measured independently.
    X_check, _ = paper_data("min_norm", 150, 2)
    again = positioning_error(presets.paper(), X_check, ("straight",), tension_method="min_norm")
    assert poses["straight"]["max"] == pytest.approx(np.nanmax(again.error["straight"]), rel=1e-9)
    for where in (poses, *score["paths"].values()):
        assert where["surrogate"]["max"] < where["straight"]["max"]
        # The default (horizontal-force) surrogate is about as good as the decoupled statics
        # it was trained on (it can be a little better: it is projected onto equilibrium).
        assert where["surrogate"]["max"] <= 2.0 * where["exact"]["max"] + 1e-4
    assert good["gate"]["worse_than_straight"] is False and good["gate"] == score["gate"]

    # v2: a tiny model of lp sag: worse than straight cables, marked so.
    bad = train(client, team, job_queue, rough, TINY)
    gate = bad["gate"]
    assert gate["worse_than_straight"] is True and gate["by"] in ("max", "p99")
    where = bad["metrics"]["position_error"]["poses" if gate["on"] == "poses" else "paths"]
    measured = where if gate["on"] == "poses" else where[gate["on"]]
    assert measured["surrogate"][gate["by"]] == gate["surrogate"] > gate["straight"]

    url = "/api/v1/models/sag/aliases/production"
    first = client.put(url, json={"version": 1}, headers=write)
    assert first.status_code == 200, first.text
    assert first.json()["forced"] is None and first.json()["gate"]["worse_than_straight"] is False
    # Worse than straight and another physics: 409 naming `force`, both reasons stated.
    refused = assert_problem(
        client.put(url, json={"version": 2}, headers=write), 409, field="force"
    )
    assert {e["type"] for e in refused["errors"]} == {"worse_than_straight", "physics_change"}
    assert '"force": true' in refused["detail"] and "min_norm" in refused["detail"]
    model = client.get("/api/v1/models/sag", headers=read).json()
    assert model["aliases"] == {"production": 1} and model["forced_aliases"] == {}
    forced = client.put(url, json={"version": 2, "force": True}, headers=write).json()
    assert forced["version"] == 2 and forced["previous_version"] == 1
    record = forced["forced"]
    assert record["reasons"] == ["worse_than_straight", "physics_change"] and record["at"]
    assert record["by"] is not None and record["version"] == 2
    model = client.get("/api/v1/models/sag", headers=read).json()
    assert model["aliases"] == {"production": 2} and model["forced_aliases"]["production"] == record
    # Back to v1: another physics again, so forced again, for that reason alone.
    assert_problem(client.put(url, json={"version": 1}, headers=write), 409, field="force")
    back = client.put(url, json={"version": 1, "force": True}, headers=write).json()
    assert back["forced"]["reasons"] == ["physics_change"]

    # v3: v1's files imported for the lp dataset: the same predictions, another physics.
    fis = client.get("/api/v1/models/sag/versions/1/export?format=fis", headers=read).content
    imported = client.post(
        "/api/v1/models/sag/versions/import",
        files=[("files", ("sag-fis.zip", fis, "application/zip"))],
        data={"robot_id": paper_id, "dataset_id": rough},
        headers=write,
    )
    assert imported.status_code == 201, imported.text
    third = imported.json()
    assert third["physics"]["tension_method"] == "lp"
    assert third["metrics"]["position_error"]["poses_source"] == "check_split"
    assert third["gate"]["worse_than_straight"] is False
    # Only the physics changes: 409 with that reason alone.
    moved = assert_problem(client.put(url, json={"version": 3}, headers=write), 409, field="force")
    assert [e["type"] for e in moved["errors"]] == ["physics_change"]
    assert (
        client.put("/api/v1/models/sag/aliases/lp", json={"version": 3}, headers=write).status_code
        == 200
    )

    # Compare ranks by the effector error within one physics: v1 alone, v3 ahead of v2.
    compared = client.get("/api/v1/models/sag/compare?versions=1,2,3", headers=read).json()
    assert compared["physics_key"] == [
        "catenary/min_norm/decoupled",
        "catenary/lp/decoupled",
        "catenary/lp/decoupled",
    ]
    assert compared["rank"] == [1, 2, 1] and compared["best"] == [True, False, True]
    assert [g["worse_than_straight"] for g in compared["gate"]] == [False, True, False]
    assert "position_error" not in compared["metrics"]

    # The JSON export carries its physics; the checksum stays the parameters'.
    exported = client.get("/api/v1/models/sag/versions/1/export", headers=read)
    assert exported.json()["physics"]["tension_method"] == "min_norm"
    assert exported.headers["x-checksum-sha256"] == good["checksum"]
    with zipfile.ZipFile(io.BytesIO(fis)) as archive:
        assert len(archive.namelist()) == 4


def test_a_version_is_pending_until_its_scoring_job_ends(
    client: TestClient, team: Team, job_queue: JobQueue, database: Database
) -> None:
    from workers import runner

    write, read = team.headers("write"), team.headers("read")
    paper_id = client.post("/api/v1/robots/presets/paper", headers=write).json()["id"]
    rough = add_dataset(database, paper_id, "lp", n_train=120, n_check=60)
    submitted = client.post(
        "/api/v1/models",
        json={"name": "sag", "robot_id": "paper", "dataset_id": rough, "anfis": TINY},
        headers=write,
    ).json()
    # The training alone: the version exists, its score is pending, its gate unknown.
    runner.execute(database, job_queue.settings, submitted["job_id"], enqueue=lambda _id: None)
    version = client.get("/api/v1/models/sag/versions/1", headers=read).json()
    assert version["metrics"]["position_error"] == {
        "status": "pending",
        "job_id": submitted["scoring_job_id"],
    }
    assert version["gate"] is None
    # An unscored version is not gated; the answer says it is not scored.
    early = client.put("/api/v1/models/sag/aliases/staging", json={"version": 1}, headers=write)
    assert early.status_code == 200 and early.json()["scored"] is False
    job_queue.pending.clear()
    job_queue.enqueue(submitted["scoring_job_id"])
    job_queue.run()
    scored = client.get("/api/v1/models/sag/versions/1", headers=read).json()
    assert scored["metrics"]["position_error"]["status"] == "scored"
    assert scored["gate"]["worse_than_straight"] is True
    # Now it is: moving another alias to it is refused.
    assert_problem(
        client.put("/api/v1/models/sag/aliases/production", json={"version": 1}, headers=write),
        409,
        field="force",
    )
