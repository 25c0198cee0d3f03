"""Datasets: generation as a job (feasible, reproducible, cancellable), CSV upload checked row
by row and stored atomically, download, team isolation, and the arrays the training job loads."""

from __future__ import annotations

import csv
import io
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from sqlalchemy import func, select
from starlette.testclient import TestClient

from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics
from service.datasets import reading as datasets_reading
from service.datasets import storage as datasets
from service.datasets.jobs import generate
from service.db.engine import Database
from service.db.tables import Dataset, DatasetChunk, Job, RobotRevision
from service.jobs.context import JobStopped
from service.kit.errors import Conflict, NotFound
from tests.service.conftest import JobQueue, Team, assert_problem

GENERATE = "/api/v1/robots/{}/datasets"
UPLOAD = "/api/v1/robots/{}/datasets/upload"
CSV = {"Content-Type": "text/csv"}


@pytest.fixture
def robot(client: TestClient, team: Team, robot_body: dict[str, Any]) -> dict[str, Any]:
    response = client.post("/api/v1/robots", json=robot_body, headers=team.headers("write"))
    assert response.status_code == 201, response.text
    return dict(response.json())


def _generate(client: TestClient, team: Team, robot_id: str, **body: Any) -> dict[str, Any]:
    response = client.post(
        GENERATE.format(robot_id),
        json={"n_train": 40, "n_check": 10, "seed": 7, **body},
        headers=team.headers("write"),
    )
    assert response.status_code == 202, response.text
    return dict(response.json())


def _dataset(client: TestClient, team: Team, dataset_id: str) -> dict[str, Any]:
    response = client.get(f"/api/v1/datasets/{dataset_id}", headers=team.headers("read"))
    assert response.status_code == 200, response.text
    return dict(response.json())


def _download(
    client: TestClient, team: Team, dataset_id: str, split: str = "all"
) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(split of every row, inputs, targets) of the downloaded CSV."""
    response = client.get(
        f"/api/v1/datasets/{dataset_id}/data?split={split}", headers=team.headers("read")
    )
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(response.text)))
    header, body = rows[0], rows[1:]
    assert header[:4] == ["split", "x", "y", "z"]
    values = np.array([[float(v) for v in row[1:]] for row in body]).reshape(-1, len(header) - 1)
    return [row[0] for row in body], values[:, :3], values[:, 3:]


def _stored(database: Database, robot_id: str) -> tuple[int, int]:
    """(datasets, chunks) stored for a robot revision."""
    with database.read_session() as session:
        n_datasets = session.scalar(
            select(func.count()).select_from(Dataset).where(Dataset.robot_id == robot_id)
        )
        n_chunks = session.scalar(
            select(func.count())
            .select_from(DatasetChunk)
            .join(Dataset, Dataset.id == DatasetChunk.dataset_id)
            .where(Dataset.robot_id == robot_id)
        )
    return int(n_datasets or 0), int(n_chunks or 0)


def _core_robot(database: Database, robot_id: str) -> Robot:
    with database.read_session() as session:
        row = session.get(RobotRevision, robot_id)
        assert row is not None
        return Robot.from_dict(row.config)


# -- generation -------------------------------------------------------------------------------
def test_generated_points_are_feasible_and_targets_are_the_core_sag(
    client: TestClient, team: Team, robot: dict[str, Any], job_queue: JobQueue, database: Database
) -> None:
    submitted = _generate(client, team, robot["id"], tension_method="min_norm")
    assert _dataset(client, team, submitted["dataset_id"])["status"] == "queued"
    assert job_queue.run() == {submitted["job_id"]: "succeeded"}
    data = _dataset(client, team, submitted["dataset_id"])
    assert data["status"] == "ready" and data["source"] == "generated"
    assert (data["n_train"], data["n_check"], data["n_cables"]) == (40, 10, 4)
    assert data["robot_id"] == robot["id"] and data["robot_name"] == "paper-copy"
    assert data["spec"]["seed"] == 7 and data["spec"]["tension_method"] == "min_norm"
    assert len(data["checksum"]) == 64 and data["job_id"] == submitted["job_id"]
    job = client.get(f"/api/v1/jobs/{submitted['job_id']}", headers=team.headers("read")).json()
    assert job["progress"] == {"fraction": 1.0, "points_done": 50, "points_total": 50}
    assert job["result"]["dataset_id"] == submitted["dataset_id"]

    splits, inputs, targets = _download(client, team, submitted["dataset_id"])
    assert splits == ["train"] * 40 + ["check"] * 10
    exact = inverse_kinematics(
        _core_robot(database, robot["id"]), inputs, tension_method="min_norm"
    )
    assert exact.ok.all()
    assert_allclose(targets, exact.sag_length, rtol=0, atol=0)
    low, high = robot["workspace_box"]["min"], robot["workspace_box"]["max"]
    assert np.all((inputs >= low) & (inputs <= high))
    train = data["summary"]["train"]
    assert train["n"] == 40 and train["outside_workspace_box"] == 0
    assert train["inputs"]["z"]["min"] == pytest.approx(inputs[:40, 2].min(), rel=0, abs=0)
    assert train["sag"][3]["std"] == pytest.approx(targets[:40, 3].std(), rel=1e-12, abs=0)

    X_train, Y_train, X_check, Y_check = datasets.load_arrays(
        database.read_session(), submitted["dataset_id"]
    )
    assert X_train.dtype == np.float64 and Y_check.shape == (10, 4)
    assert_allclose(np.vstack([X_train, X_check]), inputs, rtol=0, atol=0)
    assert_allclose(np.vstack([Y_train, Y_check]), targets, rtol=0, atol=0)


@pytest.mark.parametrize("sampling", ["uniform", "sobol", "grid"])
def test_same_seed_same_bytes_another_seed_other_data(
    client: TestClient,
    team: Team,
    robot: dict[str, Any],
    job_queue: JobQueue,
    database: Database,
    sampling: str,
) -> None:
    # A box reaching past the wrench-feasible workspace: infeasible candidates must be re-drawn.
    box = {"min": [-3.9, -3.9, 0.05], "max": [3.9, 3.9, 3.9]}
    ids = [
        _generate(
            client,
            team,
            robot["id"],
            sampling=sampling,
            seed=seed,
            workspace_box=box,
            n_train=30,
            n_check=8,
        )["dataset_id"]
        for seed in (1, 1, 2)
    ]
    job_queue.run()
    first, again, other = (_dataset(client, team, i) for i in ids)
    assert {first["status"], again["status"], other["status"]} == {"ready"}
    assert first["checksum"] == again["checksum"]
    assert first["summary"]["sampling"]["acceptance"] < 1.0
    _, inputs, targets = _download(client, team, ids[0])
    assert inputs.shape == (38, 3)
    exact = inverse_kinematics(_core_robot(database, robot["id"]), inputs)
    assert exact.ok.all()
    assert_allclose(targets, exact.sag_length, rtol=0, atol=0)
    if sampling == "grid":  # the seed only picks the checking nodes of the same grid
        _, other_inputs, _ = _download(client, team, ids[2])
        assert sorted(map(tuple, inputs)) == sorted(map(tuple, other_inputs))
    assert first["checksum"] != other["checksum"]


def test_cancel_of_a_queued_generation(
    client: TestClient, team: Team, robot: dict[str, Any], job_queue: JobQueue, database: Database
) -> None:
    submitted = _generate(client, team, robot["id"])
    response = client.post(
        f"/api/v1/jobs/{submitted['job_id']}/cancel", headers=team.headers("write")
    )
    assert response.status_code == 202
    assert job_queue.run() == {submitted["job_id"]: "skipped"}
    data = _dataset(client, team, submitted["dataset_id"])
    assert data["status"] == "cancelled" and data["summary"] is None
    assert _stored(database, robot["id"]) == (1, 0)
    assert_problem(
        client.get(
            f"/api/v1/datasets/{submitted['dataset_id']}/data", headers=team.headers("read")
        ),
        409,
    )


def test_a_cancel_seen_at_a_progress_report_stops_the_generation(
    client: TestClient, team: Team, robot: dict[str, Any], database: Database, make_settings: Any
) -> None:
    submitted = _generate(client, team, robot["id"], n_train=200_000, n_check=0)
    with database.read_session() as session:
        job = session.get(Job, submitted["job_id"])
        assert job is not None
        params, team_id = dict(job.params), job.team_id
    reports: list[dict[str, Any]] = []

    class CancelledContext:
        job_id, kind, attempt = submitted["job_id"], "dataset", 1
        db, settings = database, make_settings()

        def __init__(self) -> None:
            self.params, self.team_id = params, team_id

        def progress(self, **fields: Any) -> None:
            reports.append(fields)
            if len(reports) == 2:  # the first batch is done: now the job reads cancelled
                raise JobStopped("cancelled")

        def check(self) -> None:
            pass

    with pytest.raises(JobStopped):
        generate(CancelledContext())
    assert reports[0] == {"fraction": 0.0, "points_done": 0, "points_total": 200_000}
    assert 0 < reports[1]["points_done"] < 200_000
    assert _stored(database, robot["id"]) == (1, 0)


def test_not_ready_download_is_409_and_get_ready_raises(
    client: TestClient, team: Team, robot: dict[str, Any], database: Database
) -> None:
    submitted = _generate(client, team, robot["id"])
    assert_problem(
        client.get(
            f"/api/v1/datasets/{submitted['dataset_id']}/data", headers=team.headers("read")
        ),
        409,
    )
    with database.read_session() as session:
        team_id = session.get(Dataset, submitted["dataset_id"]).team_id  # type: ignore[union-attr]
        with pytest.raises(Conflict, match="queued"):
            datasets_reading.get_ready(session, team_id, submitted["dataset_id"])
        with pytest.raises(NotFound):
            datasets_reading.get_ready(session, "another-team", submitted["dataset_id"])
        with pytest.raises(Conflict):
            datasets.load_arrays(session, submitted["dataset_id"])


def test_a_box_without_feasible_points_fails_the_job(
    client: TestClient, team: Team, robot: dict[str, Any], job_queue: JobQueue
) -> None:
    box = {"min": [3.9, 3.9, 0.0], "max": [3.99, 3.99, 0.05]}  # under an anchor, on the floor
    submitted = _generate(client, team, robot["id"], workspace_box=box)
    assert job_queue.run() == {submitted["job_id"]: "failed"}
    data = _dataset(client, team, submitted["dataset_id"])
    assert data["status"] == "failed" and "too few feasible points" in data["error"]


# -- grids ------------------------------------------------------------------------------------
def test_a_thin_box_gets_a_grid_in_its_plane_without_millions_of_nodes(
    client: TestClient,
    team: Team,
    robot: dict[str, Any],
    job_queue: JobQueue,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A box 1 µm high: spacing the nodes alike on the three axes gave 6.6 million nodes (1 GB)
    # for these 1,000 points; now z gets its two ends and x, y share the budget (23 x 23 x 2).
    import tracemalloc

    from cdpr import sampling

    calls: list[int] = []
    solve = sampling.inverse_kinematics

    def counted(robot: Any, poses: np.ndarray, **options: Any) -> Any:
        calls.append(len(poses))
        return solve(robot, poses, **options)

    monkeypatch.setattr(sampling, "inverse_kinematics", counted)
    box = {"min": [-2.0, -2.0, 1.0], "max": [2.0, 2.0, 1.000001]}
    ids = [
        _generate(
            client,
            team,
            robot["id"],
            sampling="grid",
            workspace_box=box,
            n_train=900,
            n_check=100,
            seed=seed,
        )["dataset_id"]
        for seed in (5, 5)
    ]
    tracemalloc.start()
    try:
        job_queue.run()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    first, again = (_dataset(client, team, i) for i in ids)
    assert first["status"] == again["status"] == "ready", first["error"]
    assert first["checksum"] == again["checksum"]
    assert first["summary"]["sampling"]["candidates"] == 23 * 23 * 2
    assert sum(calls) == 2 * 23 * 23 * 2 and max(calls) <= sampling.BATCH
    assert peak < 64 * 1024**2, peak
    _, inputs, _ = _download(client, team, ids[0])
    assert inputs.shape == (1000, 3)
    assert len(np.unique(inputs[:, 0])) == len(np.unique(inputs[:, 1])) == 23
    assert set(np.unique(inputs[:, 2]).tolist()) <= {1.0, 1.000001}


# (The grid shapes and the grid refinement are the core's: tests/cdpr/test_sampling.py.)


def test_a_grid_of_a_box_almost_without_feasible_poses_is_refused_at_submission(
    client: TestClient, team: Team, robot: dict[str, Any]
) -> None:
    box = {"min": [3.9, 3.9, 0.0], "max": [3.99, 3.99, 0.05]}  # under an anchor, on the floor
    response = client.post(
        GENERATE.format(robot["id"]),
        headers=team.headers("write"),
        json={"n_train": 1000, "sampling": "grid", "workspace_box": box},
    )
    problem = assert_problem(response, 422, field="sampling")
    assert "cap of 65536 nodes" in problem["detail"] and "probe grid" in problem["detail"]
    # The same box with `uniform` is taken (and its job fails: too few feasible points).
    assert (
        client.post(
            GENERATE.format(robot["id"]),
            headers=team.headers("write"),
            json={"n_train": 1000, "sampling": "uniform", "workspace_box": box},
        ).status_code
        == 202
    )


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"n_train": 1}, "n_train"),
        ({"n_train": 4_000_001}, "n_train"),
        ({"n_train": 10, "n_check": -1}, "n_check"),
        ({"n_train": 10, "n_check": 1_000_001}, "n_check"),
        ({"n_train": 10, "sampling": "latin"}, "sampling"),
        ({"n_train": 10, "seed": -1}, "seed"),
        ({"n_train": 10, "tension_method": "simplex"}, "tension_method"),
        ({"n_train": 10, "statics": "exact"}, "statics"),
        (
            {"n_train": 10, "workspace_box": {"min": [0, 0, 1], "max": [1, 1, 1]}},
            "workspace_box.min",
        ),
        ({"n_train": 10, "workspace_box": {"min": [0, 0, 1]}}, "workspace_box.max"),
        ({"n_train": 10, "n_points": 3}, "n_points"),
    ],
)
def test_generation_validation_names_the_field(
    client: TestClient, team: Team, robot: dict[str, Any], body: dict[str, Any], field: str
) -> None:
    response = client.post(GENERATE.format(robot["id"]), json=body, headers=team.headers("write"))
    assert_problem(response, 422, field=field)


def test_generation_needs_a_box_write_scope_and_a_robot(
    client: TestClient, team: Team, robot_body: dict[str, Any]
) -> None:
    robot_body.pop("workspace_box")
    robot_id = client.post("/api/v1/robots", json=robot_body, headers=team.headers("write")).json()[
        "id"
    ]
    response = client.post(
        GENERATE.format(robot_id), json={"n_train": 10}, headers=team.headers("write")
    )
    assert_problem(response, 422, field="workspace_box")
    assert_problem(
        client.post(GENERATE.format(robot_id), json={"n_train": 10}, headers=team.headers("read")),
        403,
    )
    assert_problem(
        client.post(
            GENERATE.format("no-such-robot"), json={"n_train": 10}, headers=team.headers("write")
        ),
        404,
    )


# -- upload -----------------------------------------------------------------------------------
def _csv(inputs: np.ndarray, targets: np.ndarray, splits: list[str] | None = None) -> str:
    header = (
        (["split"] if splits else [])
        + ["x", "y", "z"]
        + [f"sag_{j + 1}" for j in range(targets.shape[1])]
    )
    lines = [",".join(header)]
    for i, row in enumerate(np.hstack([inputs, targets]).tolist()):
        lines.append(",".join(([splits[i]] if splits else []) + [repr(v) for v in row]))
    return "\n".join(lines) + "\n"


def _measured(n: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform([-3, -3, 0.3], [3, 3, 2.9], size=(n, 3)), rng.uniform(0, 0.02, size=(n, 4))


def test_upload_round_trips_to_the_last_bit(
    client: TestClient, team: Team, robot: dict[str, Any], database: Database
) -> None:
    inputs, targets = _measured(25)
    inputs[0] = [5.0, -4.5, 3.9]  # outside the workspace box: measured data may lie anywhere
    response = client.post(
        UPLOAD.format(robot["id"]) + "?name=site-a&check_fraction=0.2",
        content=_csv(inputs, targets),
        headers={**CSV, **team.headers("write")},
    )
    assert response.status_code == 201, response.text
    data = response.json()
    assert data["source"] == "uploaded" and data["status"] == "ready" and data["name"] == "site-a"
    assert (data["n_train"], data["n_check"]) == (20, 5)
    assert data["summary"]["train"]["outside_workspace_box"] == 1
    assert data["spec"]["columns"][3:] == ["sag_1", "sag_2", "sag_3", "sag_4"]
    splits, back_inputs, back_targets = _download(client, team, data["id"])
    is_check = np.array([s == "check" for s in splits])
    order = np.concatenate(
        [np.flatnonzero(~np.isin(np.arange(25), [2, 7, 12, 17, 22])), [2, 7, 12, 17, 22]]
    )  # every fifth row, spread over the file
    assert_allclose(back_inputs, inputs[order], rtol=0, atol=0)
    assert_allclose(back_targets, targets[order], rtol=0, atol=0)
    assert is_check.sum() == 5
    _, check_inputs, _ = _download(client, team, data["id"], split="check")
    assert_allclose(check_inputs, inputs[[2, 7, 12, 17, 22]], rtol=0, atol=0)
    X_train, _, _, Y_check = datasets.load_arrays(database.read_session(), data["id"])
    assert_allclose(X_train, inputs[order[:20]], rtol=0, atol=0)
    assert_allclose(Y_check, targets[[2, 7, 12, 17, 22]], rtol=0, atol=0)


def test_a_downloaded_csv_uploads_again_as_a_multipart_file(
    client: TestClient, team: Team, robot: dict[str, Any]
) -> None:
    inputs, targets = _measured(12)
    text = _csv(inputs, targets, splits=["train"] * 9 + ["check"] * 3)
    response = client.post(
        UPLOAD.format(robot["id"]),
        files={"file": ("site-b.csv", text, "text/csv")},
        headers=team.headers("write"),
    )
    assert response.status_code == 201, response.text
    first = response.json()
    assert first["name"] == "site-b.csv" and (first["n_train"], first["n_check"]) == (9, 3)
    downloaded = client.get(
        f"/api/v1/datasets/{first['id']}/data", headers=team.headers("read")
    ).content
    again = client.post(
        UPLOAD.format(robot["id"]),
        files={"file": ("again.csv", downloaded)},
        data={"name": "again"},
        headers=team.headers("write"),
    ).json()
    assert again["checksum"] == first["checksum"] and again["name"] == "again"
    response = client.post(
        UPLOAD.format(robot["id"]) + "?check_fraction=0.5",
        content=text,
        headers={**CSV, **team.headers("write")},
    )
    assert_problem(response, 422, field="check_fraction")


def test_bad_rows_are_listed_by_line_and_nothing_is_stored(
    client: TestClient, team: Team, robot: dict[str, Any], database: Database
) -> None:
    inputs, targets = _measured(10)
    lines = _csv(inputs, targets).splitlines()
    lines[2] = "1.0,2.0,3.0,0.1,0.1,0.1"  # a column short
    lines[4] = lines[4].replace(lines[4].split(",")[1], "abc", 1)
    lines[5] = "nan,0,1,0.1,0.1,0.1,0.1"
    lines[7] = "0,0,1,0.1,inf,0.1,0.1"
    lines[8] = "0,0,1e6,0.1,0.1,0.1,0.1"
    lines.insert(9, "")  # blank lines are skipped, and counted
    before = _stored(database, robot["id"])
    response = client.post(
        UPLOAD.format(robot["id"]),
        content="\n".join(lines),
        headers={**CSV, **team.headers("write")},
    )
    body = assert_problem(response, 422, field="lines[3]")
    assert [error["line"] for error in body["errors"]] == [3, 5, 6, 8, 9]
    assert "expected 7 columns, got 6" in body["errors"][0]["message"]
    assert "`y` is not a number" in body["errors"][1]["message"]
    assert "`x` is not finite" in body["errors"][2]["message"]
    assert "`sag_2` is not finite" in body["errors"][3]["message"]
    assert "beyond" in body["errors"][4]["message"]
    assert body["detail"].startswith("5 bad rows")
    assert _stored(database, robot["id"]) == before


def test_many_bad_rows_are_capped_and_counted(
    client: TestClient, team: Team, robot: dict[str, Any]
) -> None:
    text = "x,y,z,a,b,c,d\n" + "0,0,1,0,0,0,zero\n" * 250
    body = assert_problem(
        client.post(
            UPLOAD.format(robot["id"]), content=text, headers={**CSV, **team.headers("write")}
        ),
        422,
    )
    assert len(body["errors"]) == 100 and body["errors"][-1]["line"] == 101
    assert body["detail"].startswith("250 bad rows") and "first 100" in body["detail"]


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("x,y,z,sag_1,sag_2,sag_3\n0,0,1,0,0,0\n0,0,1,0,0,0\n", "header"),  # 3 sags, 4 cables
        ("0,0,1,0,0,0,0\n0,0,1,0,0,0,0\n", "header"),  # no header
        ("", "body"),
        ("x,y,z,s1,s2,s3,s4\n0,0,1,0,0,0,0\n", "body"),  # one row: too few to train on
        ("split,x,y,z,s1,s2,s3,s4\ntest,0,0,1,0,0,0,0\n", "lines[2]"),
    ],
)
def test_upload_shape_errors_name_what_is_wrong(
    client: TestClient, team: Team, robot: dict[str, Any], database: Database, text: str, field: str
) -> None:
    response = client.post(
        UPLOAD.format(robot["id"]), content=text, headers={**CSV, **team.headers("write")}
    )
    assert_problem(response, 422, field=field)
    assert _stored(database, robot["id"]) == (0, 0)


def test_upload_media_type_and_parameters(
    client: TestClient, team: Team, robot: dict[str, Any]
) -> None:
    url = UPLOAD.format(robot["id"])
    assert_problem(client.post(url, json={"x": 1}, headers=team.headers("write")), 415)
    assert_problem(
        client.post(
            url + "?check_fraction=1", content="x", headers={**CSV, **team.headers("write")}
        ),
        422,
        field="check_fraction",
    )
    assert_problem(
        client.post(url, files={"other": ("a.csv", "x")}, headers=team.headers("write")),
        422,
        field="file",
    )
    assert_problem(
        client.post(
            url,
            files={"file": ("a.csv", "x")},
            data={"check_fraction": "x"},
            headers=team.headers("write"),
        ),
        422,
        field="check_fraction",
    )
    assert_problem(client.post(url, content="x", headers={**CSV, **team.headers("read")}), 403)


# -- reading ----------------------------------------------------------------------------------
def test_list_filters_pages_and_hides_other_teams(
    client: TestClient,
    team: Team,
    make_team: Any,
    robot: dict[str, Any],
    robot_body: dict[str, Any],
) -> None:
    inputs, targets = _measured(4)
    uploaded = client.post(
        UPLOAD.format(robot["id"]),
        content=_csv(inputs, targets),
        headers={**CSV, **team.headers("write")},
    ).json()
    generated = _generate(client, team, robot["id"])
    robot_body["name"] = "other-robot"
    other_robot = client.post(
        "/api/v1/robots", json=robot_body, headers=team.headers("write")
    ).json()
    _generate(client, team, other_robot["id"])

    def listing(query: str, who: Team = team) -> dict[str, Any]:
        response = client.get(f"/api/v1/datasets{query}", headers=who.headers("read"))
        assert response.status_code == 200, response.text
        return dict(response.json())

    assert listing("")["total"] == 3
    assert [d["id"] for d in listing("?source=uploaded")["items"]] == [uploaded["id"]]
    by_robot = listing(f"?robot_id={robot['id']}")
    assert {d["id"] for d in by_robot["items"]} == {uploaded["id"], generated["dataset_id"]}
    assert listing("?robot_id=paper-copy@1")["total"] == 2
    page = listing("?limit=1&offset=1")
    assert (page["total"], page["limit"], page["offset"], len(page["items"])) == (3, 1, 1, 1)
    assert_problem(
        client.get("/api/v1/datasets?source=measured", headers=team.headers("read")),
        422,
        field="source",
    )

    stranger = make_team()
    assert listing("", who=stranger)["total"] == 0
    for path in (f"/api/v1/datasets/{uploaded['id']}", f"/api/v1/datasets/{uploaded['id']}/data"):
        assert_problem(client.get(path, headers=stranger.headers("read")), 404)
    assert_problem(
        client.get(f"/api/v1/datasets?robot_id={robot['id']}", headers=stranger.headers("read")),
        404,
    )
    assert_problem(
        client.post(
            UPLOAD.format(robot["id"]),
            content=_csv(inputs, targets),
            headers={**CSV, **stranger.headers("write")},
        ),
        404,
    )
    assert_problem(client.get("/api/v1/datasets/not-an-id", headers=team.headers("read")), 422)


def test_a_sample_of_a_split_reads_chunk_by_chunk(
    client: TestClient,
    team: Team,
    robot: dict[str, Any],
    database: Database,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(datasets, "CHUNK_ROWS", 64)  # 250 training rows in 4 chunks
    rng = np.random.default_rng(3)
    rows = np.column_stack([rng.uniform(-2, 2, (250, 3)), rng.uniform(0, 0.05, (250, 4))])
    text = "x,y,z,sag_1,sag_2,sag_3,sag_4\n" + "".join(
        ",".join(repr(float(v)) for v in row) + "\n" for row in rows
    )
    response = client.post(
        UPLOAD.format(robot["id"]), content=text.encode(), headers={**CSV, **team.headers("write")}
    )
    assert response.status_code == 201, response.text
    dataset_id = response.json()["id"]
    assert _stored(database, robot["id"]) == (1, 4)
    with database.read_session() as session:
        X, Y, _, _ = datasets.load_arrays(session, dataset_id)
        inputs, targets, n = datasets.sample_split(session, dataset_id, "train", limit=100, seed=11)
        again = datasets.sample_split(session, dataset_id, "train", limit=100, seed=11)
        everything = datasets.sample_split(session, dataset_id, "train", limit=250, seed=11)
        empty = datasets.sample_split(session, dataset_id, "check", limit=100, seed=11)
    chosen = np.sort(np.random.default_rng(11).choice(250, size=100, replace=False))
    assert n == 250 and len(np.unique(chosen)) == 100
    np.testing.assert_array_equal(inputs, X[chosen])
    np.testing.assert_array_equal(targets, Y[chosen])
    np.testing.assert_array_equal(again[0], inputs)
    np.testing.assert_array_equal(everything[0], X)
    np.testing.assert_array_equal(everything[1], Y)
    assert empty[0].shape == (0, 3) and empty[1].shape == (0, 4) and empty[2] == 0
