"""Benchmark: background jobs through the API with real worker processes, against the same
computation called in this process.

Starts the API (``cdpr-sag serve --no-worker``) and workers on 127.0.0.1 with a temporary
embedded data dir (SQLite + SqliteHuey), then measures

1. a 1,000,000-point dataset (sobol, catenary, lp, decoupled): time from the POST to the job's
   `succeeded`, with one worker; baseline: ``sample_workspace`` of the same size in this process
   (what the job computes, without storing it);
2. training the seed paper's model (27 rules, Gaussian MFs, hybrid, 100 epochs, 3998 training
   and 1001 checking points) through ``POST /api/v1/models``, POST to a registered version;
   baseline: ``ANFIS.fit`` on the same arrays (downloaded from the API) in this process;

1 and 2 are the best of three, API and baseline alternating.
3. job throughput: 40 dataset jobs (of 500 points: overhead-bound; of 50,000 points: compute-
   bound) queued with no worker running, then drained by one worker, and again by two workers
   (one thread each): jobs/s from the first claim to the last finish, and the ratio; on the
   embedded default and, with --postgres-url and --redis-url (default: $CDPR_TEST_POSTGRES_URL
   and $CDPR_TEST_REDIS_URL), again on PostgreSQL + Redis (a fresh database and key prefix,
   removed afterwards).

Run: ``.venv/bin/python bench/jobs.py`` (or ``make bench``); ``--quick`` for smaller sizes.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
# On the import path: the repository root, for the end-to-end harness in tests/e2e.
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from cdpr import presets  # noqa: E402
from cdpr.anfis import ANFIS  # noqa: E402
from cdpr.workspace import sample_workspace  # noqa: E402
from tests.e2e.harness import Stack  # noqa: E402

REPEATS = 3
PAPER_ANFIS = {"mfs_per_input": 3, "mf_type": "gauss", "method": "hybrid", "epochs": 100}


def machine() -> str:
    model = "unknown CPU"
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            model = line.split(":", 1)[1].strip()
            break
    return f"{model}, {os.cpu_count()} logical CPUs"


def submit_dataset(
    stack: Stack, robot_id: str, n_train: int, n_check: int, seed: int
) -> tuple[str, str]:
    body = {"n_train": n_train, "n_check": n_check, "sampling": "sobol", "seed": seed}
    answer = stack.call("POST", f"/api/v1/robots/{robot_id}/datasets", expect=202, json=body).json()
    return str(answer["job_id"]), str(answer["dataset_id"])


def dataset_time(stack: Stack, robot_id: str, n_points: int) -> float:
    start = time.perf_counter()
    job_id, _ = submit_dataset(stack, robot_id, n_points, 0, seed=11)
    stack.wait_job(job_id, ["succeeded"], timeout=1800)
    return time.perf_counter() - start


def dataset_baseline(n_points: int) -> float:
    robot = presets.paper()
    start = time.perf_counter()
    sample_workspace(robot, n_points, sampling="sobol", seed=11)
    return time.perf_counter() - start


def load_dataset(stack: Stack, dataset_id: str) -> tuple[np.ndarray, ...]:
    """(X, Y, X_check, Y_check) as the API serves them (contiguous float64)."""
    csv = stack.call(
        "GET", f"/api/v1/datasets/{dataset_id}/data", params={"split": "all", "format": "csv"}
    ).text.splitlines()
    header = csv[0].split(",")
    rows = [line.split(",") for line in csv[1:]]
    split = np.array([row[header.index("split")] for row in rows])
    values = np.array([[float(v) for v in row[header.index("x") :]] for row in rows])
    train, check = split == "train", split == "check"
    return tuple(
        np.ascontiguousarray(part)
        for part in (values[train, :3], values[train, 3:], values[check, :3], values[check, 3:])
    )


def training_time(stack: Stack, robot_id: str, dataset_id: str) -> float:
    """POST /api/v1/models to the job's `succeeded` (a registered version)."""
    start = time.perf_counter()
    answer = stack.call(
        "POST",
        "/api/v1/models",
        expect=202,
        json={
            "name": "paper-bench",
            "robot_id": robot_id,
            "dataset_id": dataset_id,
            "anfis": PAPER_ANFIS,
        },
    ).json()
    job = stack.wait_job(answer["job_id"], ["succeeded"], timeout=600)
    assert job["result"]["version"] >= 1
    return time.perf_counter() - start


def training_baseline(arrays: tuple[np.ndarray, ...]) -> float:
    X, Y, Xc, Yc = arrays
    start = time.perf_counter()
    ANFIS(**PAPER_ANFIS).fit(X, Y, X_check=Xc, y_check=Yc)
    return time.perf_counter() - start


def throughput(
    stack: Stack, robot_id: str, jobs: int, points: int, seed0: int, workers: int
) -> float:
    """Queue ``jobs`` with no worker running, start ``workers``, and count jobs per second from
    the first claim to the last finish (the jobs' own timestamps: worker start-up excluded)."""
    while stack.workers:
        stack.kill(stack.workers.pop(), signal.SIGINT)
    ids = [submit_dataset(stack, robot_id, points, 0, seed=seed0 + k)[0] for k in range(jobs)]
    for _ in range(workers):
        stack.start_worker(threads=1)
    done = [stack.wait_job(job_id, ["succeeded"], timeout=600) for job_id in ids]
    first = min(datetime.fromisoformat(job["started_at"]) for job in done)
    last = max(datetime.fromisoformat(job["finished_at"]) for job in done)
    return jobs / (last - first).total_seconds()


def best_of(measured: Callable[[], float], baseline: Callable[[], float]) -> tuple[float, float]:
    """Best of REPEATS of each, alternating, so that both see the same machine."""
    best = [float("inf"), float("inf")]
    for _ in range(REPEATS):
        best = [min(best[0], measured()), min(best[1], baseline())]
    return best[0], best[1]


def throughputs(stack: Stack, robot_id: str, n_jobs: int, label: str) -> None:
    for points in (500, 50_000):
        one = throughput(stack, robot_id, n_jobs, points, seed0=1000, workers=1)
        two = throughput(stack, robot_id, n_jobs, points, seed0=2000, workers=2)
        print(
            f"throughput ({label}), {n_jobs} dataset jobs of {points:,} points: 1 worker "
            f"{one:.1f} jobs/s, 2 workers {two:.1f} jobs/s, ratio {two / one:.2f}"
        )


def scale_out(tmp: Path, postgres_url: str, redis_url: str, n_jobs: int) -> None:
    """The throughput part on PostgreSQL (a fresh database, dropped after) and Redis (a fresh
    key prefix, deleted after)."""
    import uuid

    from tests.service.conftest import _fresh_postgres_database, delete_redis_keys

    url, drop = _fresh_postgres_database(postgres_url)
    name = f"cdpr-bench-{uuid.uuid4().hex[:8]}"
    stack = Stack(
        tmp / "scale-out",
        {
            "CDPR_DATABASE_URL": url,
            "CDPR_QUEUE_URL": redis_url,
            "CDPR_QUEUE_NAME": name,
            "CDPR_JOB_HEARTBEAT_SECONDS": "2",
            "CDPR_JOB_STALE_SECONDS": "60",
        },
    )
    stack.data_dir.mkdir()
    try:
        stack.start_api()
        robot_id = str(stack.call("POST", "/api/v1/robots/presets/paper", expect=201).json()["id"])
        throughputs(stack, robot_id, n_jobs, "PostgreSQL + Redis")
    finally:
        stack.stop()
        delete_redis_keys(redis_url, name)
        drop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100k points, 20 jobs")
    parser.add_argument(
        "--postgres-url",
        default=os.environ.get("CDPR_TEST_POSTGRES_URL"),
        help="also measure throughput on PostgreSQL + Redis (default: "
        "$CDPR_TEST_POSTGRES_URL; a fresh database is made and dropped)",
    )
    parser.add_argument(
        "--redis-url",
        default=os.environ.get("CDPR_TEST_REDIS_URL"),
        help="with --postgres-url (default: $CDPR_TEST_REDIS_URL)",
    )
    args = parser.parse_args()
    n_points = 100_000 if args.quick else 1_000_000
    n_jobs = 20 if args.quick else 40
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="cdpr-bench-jobs-") as tmp:
        stack = Stack(
            Path(tmp) / "one", {"CDPR_JOB_HEARTBEAT_SECONDS": "2", "CDPR_JOB_STALE_SECONDS": "60"}
        )
        stack.data_dir.mkdir()
        try:
            stack.start_api()
            stack.start_worker(threads=1)
            robot_id = str(
                stack.call("POST", "/api/v1/robots/presets/paper", expect=201).json()["id"]
            )
            api, core = best_of(
                lambda: dataset_time(stack, robot_id, n_points), lambda: dataset_baseline(n_points)
            )
            print(
                f"dataset {n_points:,} points (sobol, catenary, lp, decoupled): "
                f"API + worker {api:.2f} s, core in-process {core:.2f} s, "
                f"ratio {api / core:.2f}"
            )
            job_id, dataset_id = submit_dataset(stack, robot_id, 3998, 1001, seed=1)
            stack.wait_job(job_id, ["succeeded"], timeout=600)
            arrays = load_dataset(stack, dataset_id)
            api_train, core_train = best_of(
                lambda: training_time(stack, robot_id, dataset_id),
                lambda: training_baseline(arrays),
            )
            print(
                f"training the paper's model (27 rules, hybrid, 100 epochs, 3998/1001 points):"
                f" API + worker {api_train:.2f} s, ANFIS.fit in-process {core_train:.2f} s, "
                f"ratio {api_train / core_train:.2f}"
            )
            throughputs(stack, robot_id, n_jobs, "SQLite + SqliteHuey")
        finally:
            stack.stop()
        if args.postgres_url and args.redis_url:
            scale_out(Path(tmp), args.postgres_url, args.redis_url, n_jobs)


if __name__ == "__main__":
    main()
