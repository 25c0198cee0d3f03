"""Scale-out for real (issue 15): a worker on another "host" shares nothing with the API but
the database and queue URLs. It runs with its own empty data directory and another working
directory against PostgreSQL + Redis, and processes every job kind (dataset generation,
training, a trajectory batch with its artifacts); afterwards both of its directories are still
empty, so nothing it did depended on, or left, a local file.

Needs CDPR_TEST_POSTGRES_URL and CDPR_TEST_REDIS_URL (`.ci/run` sets them).
"""

from __future__ import annotations

import csv
import io
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.e2e.harness import Stack
from tests.service.conftest import (
    POSTGRES_URL,
    REDIS_URL,
    _fresh_postgres_database,
    delete_redis_keys,
)
from workers.kinds import HANDLERS

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.postgres,
    pytest.mark.redis,
    pytest.mark.skipif(
        not (POSTGRES_URL and REDIS_URL),
        reason="needs CDPR_TEST_POSTGRES_URL and CDPR_TEST_REDIS_URL",
    ),
]


@pytest.fixture
def stack(tmp_path: Path) -> Iterator[Stack]:
    """The API alone (no worker beside it) on PostgreSQL + Redis, a fresh database and prefix."""
    assert POSTGRES_URL is not None and REDIS_URL is not None
    url, drop = _fresh_postgres_database(POSTGRES_URL)
    name = f"cdpr-e2e-{uuid.uuid4().hex[:8]}"
    api_dir = tmp_path / "api-host"
    api_dir.mkdir()
    deployment = Stack(
        api_dir, {"CDPR_DATABASE_URL": url, "CDPR_QUEUE_URL": REDIS_URL, "CDPR_QUEUE_NAME": name}
    )
    try:
        deployment.start_api()
        yield deployment
    finally:
        deployment.stop()
        delete_redis_keys(REDIS_URL, name)
        drop()


def test_a_worker_sharing_only_the_urls_runs_every_job_kind(stack: Stack, tmp_path: Path) -> None:
    worker_data, worker_cwd = tmp_path / "worker-host" / "data", tmp_path / "worker-host" / "cwd"
    worker_data.mkdir(parents=True)
    worker_cwd.mkdir()
    stack.start_worker(threads=2, env={"CDPR_DATA_DIR": str(worker_data)}, cwd=worker_cwd)
    done: dict[str, str] = {}

    robot_id = str(stack.call("POST", "/api/v1/robots/presets/paper", expect=201).json()["id"])
    generated = stack.call(
        "POST",
        f"/api/v1/robots/{robot_id}/datasets",
        expect=202,
        json={"n_train": 300, "n_check": 100, "sampling": "sobol", "seed": 3},
    ).json()
    done["dataset"] = stack.wait_job(generated["job_id"], ["succeeded"])["kind"]
    dataset = stack.call("GET", f"/api/v1/datasets/{generated['dataset_id']}").json()
    assert dataset["status"] == "ready" and dataset["n_train"] == 300

    training = stack.call(
        "POST",
        "/api/v1/models",
        expect=202,
        json={
            "name": "remote",
            "robot_id": robot_id,
            "dataset_id": generated["dataset_id"],
            "anfis": {"mfs_per_input": 2, "epochs": 3},
        },
    ).json()
    job = stack.wait_job(training["job_id"], ["succeeded"])
    done["training"] = job["kind"]
    assert job["result"]["version"] == 1
    # The version is scored at the effector by a job of its own, after the training.
    scoring = stack.wait_job(training["scoring_job_id"], ["succeeded"])
    done["scoring"] = scoring["kind"]
    version = stack.call("GET", "/api/v1/models/remote/versions/1").json()
    assert version["metrics"]["position_error"]["status"] == "scored"

    paths = [
        {
            "name": f"ellipse-{k}",
            "path": {"type": "ellipse", "nodes": 50, "radii": [2.0 - 0.2 * k, 1.0]},
        }
        for k in range(3)
    ]
    batch = stack.call(
        "POST",
        f"/api/v1/robots/{robot_id}/trajectories/batches",
        expect=202,
        json={"paths": paths, "surrogate": "remote/1"},
    ).json()
    job = stack.wait_job(batch["job_id"], ["succeeded"])
    done["trajectory_batch"] = job["kind"]
    assert sorted(job["result"]["artifacts"]) == ["results.csv", "results.json"]
    table = list(
        csv.DictReader(
            io.StringIO(
                stack.call("GET", f"/api/v1/jobs/{batch['job_id']}/artifacts/results.csv").text
            )
        )
    )
    assert len(table) == 3 * 50
    assert {row["name"] for row in table} == {"ellipse-0", "ellipse-1", "ellipse-2"}
    assert all(row["sag_predicted_1"] for row in table if row["status"] == "ok")
    results = stack.call("GET", f"/api/v1/jobs/{batch['job_id']}/artifacts/results.json").json()
    assert [path["name"] for path in results["paths"]] == ["ellipse-0", "ellipse-1", "ellipse-2"]
    assert job["result"]["surrogate"]["name"] == "remote"

    assert set(done) == set(HANDLERS), "every job kind ran on the remote worker"
    # Nothing stays on the worker's host: its data directory holds at most the empty scratch
    # directory of batch files (`tmp`, emptied when each batch is stored).
    left = [path for path in worker_data.rglob("*") if path != worker_data / "tmp"]
    assert left == [] and list(worker_cwd.iterdir()) == [], (left, list(worker_cwd.iterdir()))
