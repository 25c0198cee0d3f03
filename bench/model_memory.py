"""Memory of a model's metrics on a stored dataset: whole arrays against chunk by chunk.

What an import with a ``dataset_id`` did before (``load_arrays`` of the whole dataset, then
``ANFIS.predict`` of each split at once: ``service.models.metrics.evaluate``) and what it does
now (``service.models.evaluation.metrics``: one stored chunk at a time, predictions in blocks of
``service.models.limits.PREDICTION_BLOCK_BYTES``), on the same stored dataset and model in this
process, with the peak of traced memory (tracemalloc) and the time of each; then the same for
``limits.predict`` against ``ANFIS.predict`` on the poses of one large IK request.

Run: ``python bench/model_memory.py [--rows 200000] [--mfs 10] [--cables 4]``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# On the import path: the repository root (tests/ helpers).
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from cdpr import presets  # noqa: E402
from cdpr.anfis import ANFIS  # noqa: E402
from service.datasets import storage as datasets  # noqa: E402
from service.db import migrate  # noqa: E402
from service.db.engine import Database, make_engine  # noqa: E402
from service.db.tables import Dataset, RobotRevision, Team, utc_now  # noqa: E402
from service.models import evaluation, limits  # noqa: E402
from service.models import metrics as models  # noqa: E402

BOX = (np.array([-3.5, -3.5, 0.2]), np.array([3.5, 3.5, 3.0]))


def model_of(mfs: int, cables: int) -> ANFIS:
    """A grid of ``mfs`` Gaussian functions per input over the paper's box, random slopes."""
    rng = np.random.default_rng(0)
    premise = [
        [
            [
                [float(c), float((BOX[1][j] - BOX[0][j]) / (mfs - 1))]
                for c in np.linspace(BOX[0][j], BOX[1][j], mfs)
            ]
        ]
        * cables
        for j in range(3)
    ]
    rules = [list(rule) for rule in itertools.product(range(mfs), repeat=3)]
    consequents = rng.uniform(-1e-3, 1e-3, size=(cables, len(rules), 4))
    consequents[..., 3] += 0.01
    return ANFIS.from_dict(
        {
            "format": "cdpr.anfis/1",
            "hyper_parameters": {"mfs_per_input": mfs, "mf_type": "gauss"},
            "mf_type": "gauss",
            "single_output": False,
            "input_range": [[BOX[0][j], BOX[1][j]] for j in range(3)],
            "output_range": [[0.0, 0.05]] * cables,
            "rules": rules,
            "premise": premise,
            "consequents": consequents.tolist(),
        }
    )


def peak(work: Callable[[], Any]) -> tuple[float, float]:
    """(peak traced MiB, seconds) of ``work()``."""
    tracemalloc.start()
    started = time.perf_counter()
    work()
    elapsed = time.perf_counter() - started
    _, top = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return top / 1024**2, elapsed


def stored_dataset(db: Database, rows: int, cables: int) -> str:
    rng = np.random.default_rng(1)
    X = rng.uniform(BOX[0], BOX[1], size=(rows, 3))
    Y = rng.uniform(0.0, 0.05, size=(rows, cables))
    robot = presets.paper()
    with db.write() as session:
        team = Team(name="bench")
        session.add(team)
        session.flush()
        revision = RobotRevision(
            team_id=team.id, name="paper", revision=1, config=robot.to_dict(), created_at=utc_now()
        )
        session.add(revision)
        session.flush()
        dataset = Dataset(
            team_id=team.id,
            robot_id=revision.id,
            name="bench",
            source="uploaded",
            spec={},
            n_cables=cables,
            created_at=utc_now(),
        )
        session.add(dataset)
        session.flush()
        datasets.store(
            session,
            dataset,
            datasets.Arrays(
                X[: rows * 4 // 5], Y[: rows * 4 // 5], X[rows * 4 // 5 :], Y[rows * 4 // 5 :]
            ),
            robot=robot,
        )
        return str(dataset.id)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=200_000)
    parser.add_argument("--mfs", type=int, default=10, help="per input (10: 1,000 rules)")
    parser.add_argument("--cables", type=int, default=4)
    args = parser.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
        f"load {os.getloadavg()[0]:.2f}; {args.rows:,} rows, {args.mfs**3} rules, "
        f"{args.cables} cables"
    )
    model = model_of(args.mfs, args.cables)
    with tempfile.TemporaryDirectory() as folder:
        db = Database(make_engine(f"sqlite:///{Path(folder) / 'bench.sqlite3'}"))
        migrate.upgrade(db.engine)
        dataset_id = stored_dataset(db, args.rows, args.cables)
        with db.read_session() as session:
            dataset = session.get(Dataset, dataset_id)
            assert dataset is not None

            def whole() -> dict[str, Any]:
                X, Y, Xc, Yc = datasets.load_arrays(session, dataset_id)
                out = {}
                for split, (inputs, targets) in {"train": (X, Y), "check": (Xc, Yc)}.items():
                    predicted = np.asarray(model.predict(inputs)).reshape(targets.shape)
                    out[split] = models.split_metrics(targets, predicted)
                return out

            before_mib, before_s = peak(whole)
            after_mib, after_s = peak(lambda: evaluation.metrics(session, dataset, model))
        db.dispose()
    print(f"import metrics, whole arrays (before): {before_mib:8.1f} MiB  {before_s:6.2f} s")
    print(f"import metrics, chunk by chunk (now):  {after_mib:8.1f} MiB  {after_s:6.2f} s")
    print(
        f"  memory ratio before/now: {before_mib / after_mib:.1f}; time ratio now/before: "
        f"{after_s / before_s:.2f}"
    )
    poses = np.random.default_rng(2).uniform(BOX[0], BOX[1], size=(args.rows, 3))
    plain_mib, plain_s = peak(lambda: model.predict(poses))
    blocked_mib, blocked_s = peak(lambda: limits.predict(model, poses))
    print(f"predict {args.rows:,} poses, ANFIS.predict:  {plain_mib:8.1f} MiB  {plain_s:6.2f} s")
    print(
        f"predict {args.rows:,} poses, limits.predict: {blocked_mib:8.1f} MiB  "
        f"{blocked_s:6.2f} s  (blocks of {limits.prediction_rows(model)} rows)"
    )


if __name__ == "__main__":
    main()
