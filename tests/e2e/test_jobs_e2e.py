"""The registry end to end, with real worker processes: generate a dataset, train, watch the
progress, alias, predict through `ik`, export and re-import; and the faults: a worker SIGKILLed
mid-training, the API killed mid-upload, a cancel mid-training, a batch across a worker restart.

Runs on the embedded default (SQLite + SqliteHuey) and, when CDPR_TEST_POSTGRES_URL and
CDPR_TEST_REDIS_URL are set, on PostgreSQL + Redis.
"""

from __future__ import annotations

import io
import socket
import time
import zipfile
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from tests.e2e.harness import Stack

pytestmark = pytest.mark.e2e
Poll = Callable[[dict[str, Any]], bool]


def _paper(stack: Stack) -> str:
    return str(stack.call("POST", "/api/v1/robots/presets/paper", expect=201).json()["id"])


def _dataset(stack: Stack, robot_id: str, n_train: int, n_check: int, seed: int = 7) -> str:
    submitted = stack.call(
        "POST",
        f"/api/v1/robots/{robot_id}/datasets",
        expect=202,
        json={"n_train": n_train, "n_check": n_check, "sampling": "sobol", "seed": seed},
    ).json()
    stack.wait_job(submitted["job_id"], ["succeeded"])
    dataset = stack.call("GET", f"/api/v1/datasets/{submitted['dataset_id']}").json()
    assert dataset["status"] == "ready" and dataset["n_train"] == n_train
    return str(submitted["dataset_id"])


def _train(stack: Stack, name: str, robot_id: str, dataset_id: str, epochs: int) -> str:
    submitted = stack.call(
        "POST",
        "/api/v1/models",
        expect=202,
        json={
            "name": name,
            "robot_id": robot_id,
            "dataset_id": dataset_id,
            "anfis": {"mfs_per_input": 3, "mf_type": "gbell", "method": "hybrid", "epochs": epochs},
        },
    ).json()
    assert submitted["name"] == name
    return str(submitted["job_id"])


def _epoch_at_least(epoch: int) -> Poll:
    return lambda job: (job.get("progress") or {}).get("epoch", 0) >= epoch


def _versions(stack: Stack, name: str) -> list[int]:
    response = stack.client.get(
        f"/api/v1/models/{name}/versions", params={"include_archived": True}
    )
    if response.status_code == 404:
        return []
    assert response.status_code == 200, response.text
    return [int(item["version"]) for item in response.json()["items"]]


def test_generate_train_alias_predict_export_import(make_stack: Callable[..., Stack]) -> None:
    stack = make_stack(workers=1, threads=2)
    robot_id = _paper(stack)
    dataset_id = _dataset(stack, robot_id, n_train=600, n_check=200)
    job_id = _train(stack, "paper-sag", robot_id, dataset_id, epochs=60)
    seen: list[int] = []

    def watch(job: dict[str, Any]) -> bool:
        epoch = (job.get("progress") or {}).get("epoch")
        if epoch is not None and (not seen or seen[-1] != epoch):
            seen.append(int(epoch))
        return job["status"] == "succeeded"

    job = stack.wait_job(job_id, ["succeeded", "running", "queued"], predicate=watch)
    assert job["result"]["version"] == 1 and job["progress"]["epoch"] == 60
    assert seen == sorted(seen) and seen[-1] == 60
    version = stack.call("GET", "/api/v1/models/paper-sag/versions/1").json()
    assert version["lineage"]["dataset_id"] == dataset_id
    assert version["lineage"]["job_id"] == job_id
    check_r = (
        [cable["check"]["r"] for cable in version["metrics"]["cables"]]
        if "cables" in version["metrics"]
        else None
    )
    assert check_r is None or min(check_r) > 0.9

    stack.call(
        "PUT", "/api/v1/models/paper-sag/aliases/production", json={"version": 1, "force": True}
    )
    poses = [[0.0, 0.0, 1.0], [2.0, -1.0, 1.5], [-2.5, 2.5, 0.8]]
    by_alias = stack.call(
        "POST",
        f"/api/v1/robots/{robot_id}/ik",
        json={"poses": poses, "surrogate": "paper-sag@production"},
    ).json()
    predicted = np.array(by_alias["sag_predicted"], dtype=float)
    exact = np.array(by_alias["sag_length"], dtype=float)
    assert predicted.shape == exact.shape == (3, 4)
    assert np.max(np.abs(predicted - exact)) < 0.01  # m; the exact sag is up to ~19 mm

    exported = stack.call(
        "GET", "/api/v1/models/paper-sag/versions/1/export", params={"format": "fis"}
    )
    with zipfile.ZipFile(io.BytesIO(exported.content)) as archive:
        names = sorted(archive.namelist())
        files = [(name, archive.read(name)) for name in names]
    assert len(names) == 4 and all(name.endswith(".fis") for name in names)
    imported = stack.call(
        "POST",
        "/api/v1/models/paper-sag/versions/import",
        expect=201,
        data={"robot_id": robot_id},
        files=[("files", (name, data, "text/plain")) for name, data in files],
    )
    assert imported.json()["version"] == 2
    by_number = stack.call(
        "POST", f"/api/v1/robots/{robot_id}/ik", json={"poses": poses, "surrogate": "paper-sag/2"}
    ).json()
    np.testing.assert_array_equal(np.array(by_number["sag_predicted"]), predicted)
    assert _versions(stack, "paper-sag") == [1, 2]


def test_a_worker_killed_mid_training_is_replaced_and_one_version_appears(
    make_stack: Callable[..., Stack],
) -> None:
    stack = make_stack(workers=1)
    robot_id = _paper(stack)
    dataset_id = _dataset(stack, robot_id, n_train=3000, n_check=300)
    # 200 epochs: most of the training is left when epoch 3 is seen; all is done again after.
    job_id = _train(stack, "killed", robot_id, dataset_id, epochs=200)
    stack.wait_job(job_id, ["running"], predicate=_epoch_at_least(3))
    stack.kill(stack.workers[0])  # SIGKILL: no goodbye, the job row says `running`
    assert stack.job(job_id)["status"] == "running"
    stack.start_worker()
    job = stack.wait_job(job_id, ["succeeded"], timeout=180)
    assert job["attempts"] == 2 and job["result"]["version"] == 1
    assert _versions(stack, "killed") == [1]


def test_cancel_mid_training_leaves_no_version(make_stack: Callable[..., Stack]) -> None:
    stack = make_stack(workers=1)
    robot_id = _paper(stack)
    dataset_id = _dataset(stack, robot_id, n_train=3000, n_check=300)
    job_id = _train(stack, "cancelled", robot_id, dataset_id, epochs=2000)
    running = stack.wait_job(job_id, ["running"], predicate=_epoch_at_least(2))
    stack.call("POST", f"/api/v1/jobs/{job_id}/cancel", expect=202)
    job = stack.wait_job(job_id, ["cancelled"], timeout=60)
    assert job["progress"]["epoch"] < 2000 and running["progress"]["epoch"] >= 2
    assert _versions(stack, "cancelled") == []


def test_the_api_killed_mid_upload_stores_nothing(make_stack: Callable[..., Stack]) -> None:
    stack = make_stack(workers=0)
    robot_id = _paper(stack)
    rows = "\n".join(
        f"{x:.3f},{0.1:.3f},{1.0:.3f},0.01,0.01,0.01,0.01" for x in np.linspace(-2, 2, 20000)
    )
    body = ("x,y,z,sag_1,sag_2,sag_3,sag_4\n" + rows + "\n").encode()
    head = (
        f"POST /api/v1/robots/{robot_id}/datasets/upload?name=partial HTTP/1.1\r\n"
        f"Host: 127.0.0.1:{stack.port}\r\nAuthorization: Bearer {stack.token}\r\n"
        f"Content-Type: text/csv\r\nContent-Length: {len(body)}\r\n\r\n"
    ).encode()
    with socket.create_connection(("127.0.0.1", stack.port), timeout=10) as connection:
        connection.sendall(head + body[: len(body) // 2])
        time.sleep(0.5)  # the API is now reading the body
        assert stack.api is not None
        stack.kill(stack.api)
    stack.start_api()
    listed = stack.call("GET", "/api/v1/datasets").json()
    assert listed["total"] == 0, listed
    # And the same upload, sent whole, is stored.
    stored = stack.call(
        "POST",
        f"/api/v1/robots/{robot_id}/datasets/upload",
        expect=201,
        params={"name": "whole"},
        content=body,
        headers={"Content-Type": "text/csv"},
    ).json()
    assert stored["n_train"] + stored["n_check"] == 20000


def test_a_trajectory_batch_survives_a_worker_restart(make_stack: Callable[..., Stack]) -> None:
    nodes = 2500
    stack = make_stack(workers=1)
    robot_id = _paper(stack)
    # Coupled statics (~30k nodes/s) so that the batch runs long enough to be interrupted: 29
    # paths are left when the first is seen done.
    paths = [
        {
            "name": f"ellipse-{k}",
            "path": {"type": "ellipse", "nodes": nodes, "radii": [2.8 - 0.02 * k, 1.5]},
        }
        for k in range(30)
    ]
    job_id = stack.call(
        "POST",
        f"/api/v1/robots/{robot_id}/trajectories/batches",
        expect=202,
        json={"paths": paths, "statics": "coupled"},
    ).json()["job_id"]
    stack.wait_job(
        job_id,
        ["running"],
        predicate=lambda job: (job.get("progress") or {}).get("paths_done", 0) >= 1,
    )
    stack.kill(stack.workers[0])
    stack.start_worker()
    job = stack.wait_job(job_id, ["succeeded"], timeout=180)
    assert job["attempts"] == 2 and job["result"]["paths"] == 30
    csv_text = stack.call("GET", f"/api/v1/jobs/{job_id}/artifacts/results.csv").text
    assert csv_text.count("\n") == 1 + 30 * nodes


def test_jobs_queued_while_no_worker_runs_are_done_after_restarts(
    make_stack: Callable[..., Stack],
) -> None:
    stack = make_stack(workers=0)
    robot_id = _paper(stack)
    jobs = [
        stack.call(
            "POST",
            f"/api/v1/robots/{robot_id}/datasets",
            expect=202,
            json={"n_train": 50, "n_check": 10, "sampling": "uniform", "seed": seed},
        ).json()["job_id"]
        for seed in range(3)
    ]
    assert stack.api is not None
    stack.kill(stack.api)
    stack.start_api()
    stack.start_worker()
    for job_id in jobs:
        assert stack.wait_job(job_id, ["succeeded"])["attempts"] == 1
