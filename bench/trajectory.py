"""Benchmark: a 10,000-node path evaluated exactly and with a surrogate, in the core.

The surrogate is the paper's 27-rule ANFIS (trained here on 3998 points, 20 epochs: its accuracy
does not matter for the timing). The baseline evaluates the same path node by node with the
same core (one ``evaluate`` call per node) on a subset, scaled per node, in this process.
Run: ``.venv/bin/python bench/trajectory.py``.

``--batch [NODES]``: the peak memory of a trajectory batch job (default 500,000 nodes, the
limit for a robot of 4 cables, in paths of 100,000), evaluated and stored in a SQLite database:
the artifacts streamed into files and copied in chunks (``service.trajectories.jobs``) against
the former in-memory build (every evaluation kept, the CSV and JSON built as bytes, inserted
whole; the reference kept in tests/service/test_trajectory_batch_streaming.py). Each runs in a
fresh process; the figure is its peak resident memory (``ru_maxrss``) above what it held
before the batch, and the stored artifacts' sizes (equal in both).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from cdpr import presets  # noqa: E402
from cdpr.anfis import ANFIS  # noqa: E402
from cdpr.trajectory import ellipse, evaluate, explicit, table_ii  # noqa: E402
from cdpr.workspace import sample_workspace  # noqa: E402

NODES = 10_000
BASELINE_NODES = 200


def best_of(func, repeat: int = 5) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    robot = presets.paper()
    train = sample_workspace(robot, 3998, seed=1)
    model = ANFIS(mfs_per_input=3, mf_type="gauss", epochs=20).fit(
        train.points, train.ik.sag_length
    )
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    print(
        f"{'path':28s} {'exact ms':>9s} {'+surrogate ms':>14s} {'per-node ms':>12s} {'ratio':>7s}"
    )
    for name, path in (
        ("closed curve, 10,000 nodes", ellipse(nodes=NODES)),
        ("Table II, ~10,000 nodes", table_ii(step=0.00201)),
    ):
        exact = best_of(lambda path=path: evaluate(robot, path))
        with_model = best_of(lambda path=path: evaluate(robot, path, surrogate=model))
        subset = path.nodes[:BASELINE_NODES]

        def per_node(subset=subset) -> None:
            for node in subset:
                evaluate(robot, explicit(node[None, :]), surrogate=model)

        baseline = best_of(per_node, repeat=1) / BASELINE_NODES * path.nodes.shape[0]
        print(
            f"{name:28s} {exact * 1e3:9.1f} {with_model * 1e3:14.1f} {baseline * 1e3:12.0f} "
            f"{baseline / with_model:7.0f}   ({path.nodes.shape[0]} nodes)"
        )


def _batch_run(mode: str, nodes: int, directory: str) -> None:
    """One batch in this process; prints ``peak_mb seconds csv_bytes json_bytes``."""
    import resource
    import sys
    from pathlib import Path

    # bench/http_routes.py must not shadow the standard library's http (the service imports it).
    here = Path(__file__).resolve()
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != here.parent]
    sys.path.insert(0, str(here.parents[1]))

    from sqlalchemy import func, select

    from cdpr.robot import Robot
    from service.db import migrate
    from service.db.engine import Database, make_engine
    from service.db.tables import Job, JobArtifact, RobotRevision, Team
    from service.trajectories import batch, jobs
    from tests.service.test_trajectory_batch_streaming import old_to_csv, old_to_json

    db = Database(make_engine(f"sqlite:///{directory}/{mode}.sqlite3"))
    migrate.upgrade(db.engine)
    robot = presets.paper()
    per_path = 100_000
    body = {
        "paths": [
            {"path": {"type": "ellipse", "nodes": min(per_path, nodes - start)}}
            for start in range(0, nodes, per_path)
        ]
    }
    with db.write() as session:
        team = Team(name=f"bench-{mode}")
        session.add(team)
        session.flush()
        row = RobotRevision(team_id=team.id, name="paper", revision=1, config=robot.to_dict())
        session.add(row)
        session.flush()
        job = Job(
            team_id=team.id,
            kind="trajectory_batch",
            status="running",
            params={"robot_id": row.id, "request": body, "surrogate": None},
        )
        session.add(job)
        session.flush()
        ids = (team.id, row.id, job.id)

    class Context:
        job_id, team_id, kind, attempt, settings = ids[2], ids[0], "trajectory_batch", 1, None

        def __init__(self) -> None:
            self.db = db
            self.params = {"robot_id": ids[1], "request": body, "surrogate": None}

        def progress(self, **fields: object) -> None:
            pass

        def check(self) -> None:
            pass

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    if mode == "streamed":
        commit = jobs.evaluate_batch(Context())  # type: ignore[arg-type]
        with db.write() as session:
            commit(session)
    else:  # the former build
        request = batch.TrajectoryBatchRequest.model_validate(body)
        stored = Robot.from_dict(robot.to_dict())
        paths = batch.build_paths(request, stored.n_cables)
        named = [
            (name, jobs.evaluate_path(stored, batch.single(request, index), path, None))
            for index, (name, path) in enumerate(zip(batch.names(request), paths, strict=True))
        ]
        artifacts = {
            "results.csv": old_to_csv(named, stored.n_cables),
            "results.json": old_to_json(ids[1], request, named),
        }
        with db.write() as session:
            for name, data in artifacts.items():
                session.add(
                    JobArtifact(
                        job_id=ids[2], name=name, media_type=batch.ARTIFACTS[name], data=data
                    )
                )
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with db.read_session() as session:
        sizes = dict(
            session.execute(
                select(JobArtifact.name, func.length(JobArtifact.data)).where(
                    JobArtifact.job_id == ids[2]
                )
            ).all()
        )
    print(
        f"{(peak - before) / 1024:.0f} {seconds:.1f} {sizes['results.csv']} {sizes['results.json']}"
    )


def batch_memory(nodes: int) -> None:
    import subprocess
    import sys
    import tempfile

    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load {os.getloadavg()[0]:.2f}"
    )
    print(f"trajectory batch of {nodes} nodes ({-(-nodes // 100_000)} paths), stored in SQLite")
    results = {}
    with tempfile.TemporaryDirectory() as directory:
        for mode in ("in-memory", "streamed"):
            out = subprocess.run(
                [sys.executable, __file__, "--batch-run", mode, str(nodes), directory],
                check=True,
                capture_output=True,
                text=True,
            )
            peak, seconds, csv_bytes, json_bytes = out.stdout.split()
            results[mode] = float(peak)
            print(
                f"{mode:10s} peak +{float(peak):7.0f} MB  {float(seconds):6.1f} s  "
                f"results.csv {int(csv_bytes) / 1e6:.0f} MB, "
                f"results.json {int(json_bytes) / 1e6:.0f} MB"
            )
    print(f"peak memory streamed / in-memory: {results['streamed'] / results['in-memory']:.2f}")


if __name__ == "__main__":
    import sys

    if len(sys.argv) > 1 and sys.argv[1] == "--batch-run":
        _batch_run(sys.argv[2], int(sys.argv[3]), sys.argv[4])
    elif len(sys.argv) > 1 and sys.argv[1] == "--batch":
        batch_memory(int(sys.argv[2]) if len(sys.argv) > 2 else 500_000)
    else:
        main()
