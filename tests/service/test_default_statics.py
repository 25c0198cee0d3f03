"""Issue 19 item 0: every request that takes `statics` follows the robot revision's default
(its physics report's) unless the client sets one, and every answer states the statics used."""

from __future__ import annotations

from typing import Any

from starlette.testclient import TestClient

from tests.service.conftest import JobQueue, Team
from tests.service.test_models_gate import HEAVY

# The heavy-cable rig with a box to grid and sample (its report still says coupled).
RIG = {**HEAVY, "workspace_box": {"min": [-4, -3, 5], "max": [4, 3, 7]}}
NODES = {"type": "nodes", "nodes": [[0.0, 0.0, 6.0], [1.0, 0.5, 6.2], [2.0, 1.0, 6.5]]}


def test_the_revision_default_statics_everywhere_and_an_explicit_one_wins(
    client: TestClient, team: Team, job_queue: JobQueue
) -> None:
    write, read = team.headers("write"), team.headers("read")
    rig = client.post("/api/v1/robots", json=RIG, headers=write).json()
    assert (rig["statics"], rig["statics_source"]) == ("coupled", "report"), rig
    paper = client.post("/api/v1/robots/presets/paper", headers=write).json()
    assert paper["statics"] == "decoupled"

    def evaluate(robot: str, **extra: Any) -> dict[str, Any]:
        answer = client.post(
            f"/api/v1/robots/{robot}/trajectories/evaluate",
            json={"path": NODES, **extra},
            headers=read,
        )
        assert answer.status_code == 200, answer.text
        return dict(answer.json())

    assert evaluate("heavy-rig")["statics"] == "coupled"
    assert evaluate("heavy-rig", statics="decoupled")["statics"] == "decoupled"
    assert evaluate("paper", path={"type": "ellipse", "nodes": 8})["statics"] == "decoupled"

    def workspace(robot: str, query: str = "") -> dict[str, Any]:
        answer = client.get(f"/api/v1/robots/{robot}/workspace?nx=2&ny=2&nz=2{query}", headers=read)
        assert answer.status_code == 200, answer.text
        return dict(answer.json())

    assert workspace("heavy-rig")["statics"] == "coupled"
    assert workspace("heavy-rig", "&statics=decoupled")["statics"] == "decoupled"
    assert workspace("paper")["statics"] == "decoupled"
    errors = workspace("heavy-rig", "&quantity=position_error&model=straight")
    assert errors["statics"] == "coupled" and errors["quantity"] == "position_error"

    def dataset(robot: str, **extra: Any) -> tuple[dict[str, Any], dict[str, Any]]:
        submitted = client.post(
            f"/api/v1/robots/{robot}/datasets",
            json={"n_train": 4, "n_check": 2, "sampling": "sobol", "seed": 3, **extra},
            headers=write,
        )
        assert submitted.status_code == 202, submitted.text
        ids = submitted.json()
        job = client.get(f"/api/v1/jobs/{ids['job_id']}", headers=read).json()
        found = client.get(f"/api/v1/datasets/{ids['dataset_id']}", headers=read).json()
        return job, found

    job, found = dataset("heavy-rig")
    assert job["params"]["statics"] == "coupled" and found["physics"]["statics"] == "coupled"
    assert "coupled" in found["name"]
    job, found = dataset("heavy-rig", statics="decoupled")
    assert job["params"]["statics"] == "decoupled" == found["physics"]["statics"]
    job, found = dataset("paper")
    assert job["params"]["statics"] == "decoupled" == found["physics"]["statics"]

    # A batch: its params and its result say the statics (and so does each path's JSON).
    batch = client.post(
        "/api/v1/robots/heavy-rig/trajectories/batches",
        json={"paths": [{"path": NODES}]},
        headers=write,
    )
    assert batch.status_code == 202, batch.text
    batch_id = batch.json()["job_id"]
    job = client.get(f"/api/v1/jobs/{batch_id}", headers=read).json()
    assert job["params"]["request"]["statics"] == "coupled"
    job_queue.run()
    job = client.get(f"/api/v1/jobs/{batch_id}", headers=read).json()
    assert job["status"] == "succeeded", job
    assert job["result"]["statics"] == "coupled"
    for job_id, statics in ((job["id"], "coupled"),):
        paths = client.get(f"/api/v1/jobs/{job_id}/artifacts/results.json", headers=read)
        assert [path["statics"] for path in paths.json()["paths"]] == [statics]
    # The dataset jobs ran too: each result names the statics of its targets.
    jobs = client.get("/api/v1/jobs?kind=dataset", headers=read).json()["items"]
    assert sorted(j["result"]["statics"] for j in jobs if j["status"] == "succeeded") == [
        "coupled",
        "decoupled",
        "decoupled",
    ]


def test_the_openapi_statics_says_the_default_is_the_revisions(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    wanted = "default: the robot revision's default statics (see its physics report)"
    schemas = spec["components"]["schemas"]
    for name in ("IKRequest", "TrajectoryRequest", "TrajectoryBatchRequest", "DatasetCreate"):
        field = schemas[name]["properties"]["statics"]
        assert wanted in field["description"] and "default" not in field, (name, field)
    (param,) = (
        p
        for p in spec["paths"]["/api/v1/robots/{robot_id}/workspace"]["get"]["parameters"]
        if p["name"] == "statics"
    )
    assert wanted in param["description"] and "default" not in param["schema"]


def test_a_surrogates_statics_wins_over_the_revisions() -> None:
    from cdpr import presets
    from service.kinematics.ik.schemas import IKRequest
    from service.robots.defaults import with_default_statics
    from service.robots.service import LoadedRobot

    loaded = LoadedRobot(id="r", team_id="t", robot=presets.paper(), statics="coupled")
    plain = IKRequest(poses=[[0.0, 0.0, 1.0]])
    assert with_default_statics(plain, loaded).statics == "coupled"
    # A surrogate trained on decoupled data (the value a request left out already holds).
    trained = {"statics": "decoupled", "tension_method": "lp"}
    assert with_default_statics(plain, loaded, surrogate_physics=trained).statics == "decoupled"
    # Physics that does not know its statics (uploaded data): the revision's.
    unknown = {"statics": None}
    assert with_default_statics(plain, loaded, surrogate_physics=unknown).statics == "coupled"
    chosen = IKRequest(poses=[[0.0, 0.0, 1.0]], statics="decoupled")
    assert with_default_statics(chosen, loaded).statics == "decoupled"
