"""How accurate the service's default surrogate is at the end effector (issue 19, item 4).

For each case (robot, tension method, statics of the data) the script draws the data the way the
service's ``dataset`` job does (:func:`service.datasets.jobs.sample_arrays`, 3,998 training +
1,001 checking points, uniform, seed 1, the robot's workspace box), trains the model the way
the service's ``training`` job does with the defaults of ``POST /models`` without an ``anfis``
block (:func:`service.models.jobs.fit_model` with ``AnfisSettings()``), and measures the
positioning error (:mod:`cdpr.positioning`: where the effector settles, exact sagging cables,
for the lengths each model pays out) of straight cables, of the decoupled statics and of the
surrogate, along the seed's closed curve (360 nodes) and Table II path (5 cm steps) and over a
25 x 25 x 12 grid of the workspace box. ``--seed-anfis`` trains the seed's own setting instead
(27 Gaussian rules, hybrid, 100 epochs, sag target), ``--anfis JSON`` any ``anfis`` block.

Prints one table (mm): max along both paths per model; over the grid, the fraction of feasible
points where the surrogate is worse than straight cables, and max and 99th percentile per model;
and the training time (wall, in this process; the machine's load is printed with it).

Run: ``.venv/bin/python bench/surrogate_accuracy.py [--cases paper-lp,paper-min_norm,...]``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# bench/http_routes.py would shadow the standard library's http: run from the repository root.
if sys.path and Path(sys.path[0] or ".").resolve() == Path(__file__).resolve().parent:
    del sys.path[0]
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from cdpr import presets  # noqa: E402
from cdpr.forward import forward_kinematics  # noqa: E402
from cdpr.positioning import positioning_error  # noqa: E402
from cdpr.robot import Cable, Robot  # noqa: E402
from cdpr.statics import inverse_kinematics  # noqa: E402
from cdpr.surrogate import SagModel, predict_sag  # noqa: E402
from cdpr.trajectory import ellipse, table_ii  # noqa: E402
from cdpr.workspace import grid_points  # noqa: E402
from service.datasets.jobs import sample_arrays  # noqa: E402
from service.datasets.params import DatasetParams  # noqa: E402
from service.models import jobs as training_jobs  # noqa: E402
from service.models.schemas import AnfisSettings  # noqa: E402

MM = 1000.0
MODELS = ("straight", "decoupled", "surrogate")
GRID = (25, 25, 12)
N_TRAIN, N_CHECK = 3998, 1001


def large_frame() -> Robot:
    """A 12 m frame (anchors at (+-6, +-6, 6) m), 0.15 kg/m inextensible cable, a 20 kg
    effector, tensions 20 to 3000 N: sag is large (the decoupled statics leaves about 19 mm
    along an ellipse of half the frame's size)."""
    return Robot(
        name="frame12",
        anchors=np.array([[6.0, 6.0, 6.0], [-6.0, 6.0, 6.0], [-6.0, -6.0, 6.0], [6.0, -6.0, 6.0]]),
        cable=Cable(linear_density=0.15, axial_stiffness=None),
        tension_limits=np.array([20.0, 3000.0]),
        end_effector_mass=20.0,
        workspace_box=(np.array([-5.0, -5.0, 0.3]), np.array([5.0, 5.0, 4.5])),
    )


def heavy_rig() -> Robot:
    """Issue 19's heavy-cable rig: anchors at 9 m over an 18 m x 14 m field, 0.35 kg/m cable,
    12 kg payload, tensions 100 to 5000 N."""
    return Robot(
        name="heavy",
        anchors=np.array([[9.0, 7.0, 9.0], [-9.0, 7.0, 9.0], [-9.0, -7.0, 9.0], [9.0, -7.0, 9.0]]),
        cable=Cable(linear_density=0.35, axial_stiffness=None),
        tension_limits=np.array([100.0, 5000.0]),
        end_effector_mass=12.0,
        workspace_box=(np.array([-7.5, -5.5, 6.3]), np.array([7.5, 5.5, 8.7])),
    )


def seed_paths() -> dict[str, np.ndarray]:
    return {"path 1": ellipse(nodes=360).nodes, "path 2": table_ii(step=0.05).nodes}


def heavy_paths() -> dict[str, np.ndarray]:
    """Two closed curves (eq. 7 of the seed, 360 nodes) inside the heavy rig's workspace."""
    return {
        "path 1": ellipse(center=(0.0, 0.0, 7.2), radii=(5.0, 3.5), nodes=360).nodes,
        "path 2": ellipse(center=(0.0, 0.0, 8.2), radii=(6.5, 4.5), nodes=360).nodes,
    }


PATHS: dict[str, Callable[[], dict[str, np.ndarray]]] = {
    "paper": seed_paths,
    "frame12": seed_paths,
    "heavy": heavy_paths,
}
ROBOTS: dict[str, Callable[[], Robot]] = {
    "paper": presets.paper,
    "frame12": large_frame,
    "heavy": heavy_rig,
}
# case name -> (robot, tension method, statics of the data)
CASES: dict[str, tuple[str, str, str]] = {
    "paper-lp": ("paper", "lp", "decoupled"),
    "paper-min_norm": ("paper", "min_norm", "decoupled"),
    "frame12-coupled": ("frame12", "lp", "coupled"),
    "heavy-coupled": ("heavy", "lp", "coupled"),
}


@dataclass
class Measured:
    case: str
    train_seconds: float
    rows: dict[str, dict[str, float]]  # model -> figure -> mm
    worse_fraction: float
    feasible: int
    check_rmse: float  # mm, the largest over cables: the sag against the data's
    speed: dict[str, float]  # poses/s of the surrogate and of the exact statics


def dataset(robot: Robot, tension_method: str, statics: str) -> tuple[np.ndarray, ...]:
    """The splits the service's dataset job draws for this spec (uniform, seed 1)."""
    low, high = robot.workspace_box  # type: ignore[misc]
    params: dict[str, Any] = {
        "dataset_id": "bench",
        "n_train": N_TRAIN,
        "n_check": N_CHECK,
        "workspace_box": {"min": list(low), "max": list(high)},
        "sampling": "uniform",
        "seed": 1,
        "cable_model": "catenary",
        "tension_method": tension_method,
        "statics": statics,
    }
    arrays, _ = sample_arrays(robot, DatasetParams(**params), lambda done, fraction: None)
    return arrays.X_train, arrays.Y_train, arrays.X_check, arrays.Y_check


def errors_at(
    robot: Robot,
    points: np.ndarray,
    surrogate: SagModel,
    tension_method: str,
    statics: str,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Positioning error (m) per model at the poses, and where the data's statics solves them.

    Straight cables and the decoupled statics by :func:`cdpr.positioning.positioning_error`;
    the surrogate's lengths are the exact chord plus its sag where the data's statics solves
    the pose (as the service's ``ik`` answers them), then the same forward kinematics."""
    exact = inverse_kinematics(
        robot, points, cable_model="catenary", tension_method=tension_method, statics=statics
    )
    feasible = exact.ok
    baseline = positioning_error(
        robot, points, ("straight", "decoupled"), tension_method=tension_method, where=feasible
    )
    errors = {model: baseline.error[model] for model in ("straight", "decoupled")}
    lengths = predict_sag(surrogate, exact, robot=robot).cable_length
    error = np.full(points.shape[0], np.nan)
    rows = np.flatnonzero(feasible & np.all(np.isfinite(lengths), axis=1))
    if rows.size:
        fk = forward_kinematics(robot, lengths[rows], initial_poses=points[rows])
        error[rows] = np.linalg.norm(fk.poses - points[rows], axis=1)
    errors["surrogate"] = error
    return errors, feasible


def measure(case: str, *, settings: AnfisSettings) -> Measured:
    robot_name, tension_method, statics = CASES[case]
    robot = ROBOTS[robot_name]()
    X, Y, Xc, Yc = dataset(robot, tension_method, statics)
    physics = {"cable_model": "catenary", "tension_method": tension_method, "statics": statics}
    started = time.perf_counter()
    fitted = training_jobs.fit_model(settings, X, Y, Xc, Yc, robot=robot, physics=physics)
    seconds = time.perf_counter() - started
    surrogate = fitted.sag_model
    check_rmse = float(np.sqrt(np.mean((surrogate.predict(Xc) - Yc) ** 2, axis=0)).max()) * MM
    speed = throughput(robot, surrogate, tension_method, statics)
    rows: dict[str, dict[str, float]] = {model: {} for model in MODELS}
    for label, nodes in PATHS[robot_name]().items():
        errors, _ = errors_at(robot, nodes, surrogate, tension_method, statics)
        for model in MODELS:
            values = errors[model]
            rows[model][label] = (
                float(np.nanmax(values)) * MM if np.any(np.isfinite(values)) else np.nan
            )
    points = grid_points(robot.workspace_box, GRID)  # type: ignore[arg-type]
    errors, feasible = errors_at(robot, points, surrogate, tension_method, statics)
    for model in MODELS:
        values = errors[model][feasible]
        rows[model]["grid max"] = float(np.nanmax(values)) * MM
        rows[model]["grid p99"] = float(np.nanpercentile(values, 99)) * MM
        rows[model]["grid unsolved"] = float(np.count_nonzero(~np.isfinite(values)))
    # A point where the surrogate's lengths find no equilibrium counts as worse.
    surrogate_error = np.where(
        np.isfinite(errors["surrogate"][feasible]), errors["surrogate"][feasible], np.inf
    )
    worse = surrogate_error > errors["straight"][feasible]
    return Measured(
        case=case,
        train_seconds=seconds,
        rows=rows,
        worse_fraction=float(np.mean(worse)),
        feasible=int(feasible.sum()),
        check_rmse=check_rmse,
        speed=speed,
    )


def throughput(
    robot: Robot, surrogate: SagModel, tension_method: str, statics: str, n: int = 20_000
) -> dict[str, float]:
    """Poses per second (best of 3, this process) of the surrogate's sag and of the exact
    inverse kinematics of the data's statics, at n random poses of the box."""
    low, high = robot.workspace_box  # type: ignore[misc]
    poses = np.random.default_rng(0).uniform(low, high, size=(n, 3))
    out = {}
    for name, run in (
        ("surrogate", lambda: surrogate.predict(poses)),
        (
            f"exact {statics}",
            lambda: inverse_kinematics(
                robot, poses[: n // 10], tension_method=tension_method, statics=statics
            ),
        ),
    ):
        best = np.inf
        for _ in range(3):
            started = time.perf_counter()
            run()
            best = min(best, time.perf_counter() - started)
        out[name] = (n if name == "surrogate" else n // 10) / best
    return out


def seed_settings() -> AnfisSettings:
    """The seed paper's ANFIS: 27 Gaussian rules, hybrid, 100 epochs, the sag as target."""
    return AnfisSettings(
        target="sag", mfs_per_input=3, mf_type="gauss", method="hybrid", epochs=100, seed=0
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--seed-anfis", action="store_true", help="the seed's 27-rule setting")
    parser.add_argument(
        "--anfis",
        default=None,
        help="an `anfis` block as JSON instead of the defaults, e.g. the defaults before issue "
        '19: \'{"target": "sag", "method": "hybrid", "epochs": 10}\'',
    )
    args = parser.parse_args()
    cases = [name for name in args.cases.split(",") if name]
    for name in cases:
        if name not in CASES:
            parser.error(f"unknown case {name!r}; known: {', '.join(CASES)}")
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
        f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}"
    )
    if args.anfis is not None:
        settings = AnfisSettings(**json.loads(args.anfis))
    else:
        settings = seed_settings() if args.seed_anfis else AnfisSettings()
    print(f"training settings: {settings.model_dump()}")
    print(
        "paths: `paper` and `frame12` path 1 = the seed's closed curve, path 2 = Table II; "
        "`heavy`: two closed curves at z = 7.2 and 8.2 m"
    )
    print(
        "| case | model | path 1 max | path 2 max | grid max | grid p99 | "
        "grid unsolved | grid: worse than straight | training s | check sag RMSE |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    speeds = []
    for name in cases:
        measured = measure(name, settings=settings)
        for model in MODELS:
            row = measured.rows[model]
            extra = (
                f"{measured.worse_fraction * 100:.2f} % of {measured.feasible} | "
                f"{measured.train_seconds:.1f} | {measured.check_rmse:.2f}"
                if model == "surrogate"
                else "— | — | —"
            )
            print(
                f"| {name} | {model} | {row['path 1']:.2f} | {row['path 2']:.2f} | "
                f"{row['grid max']:.2f} | {row['grid p99']:.2f} | {row['grid unsolved']:.0f} | "
                f"{extra} |",
                flush=True,
            )
        speeds.append(
            f"{name}: surrogate {measured.speed['surrogate']:,.0f} poses/s, "
            + ", ".join(
                f"{k} {v:,.0f} poses/s" for k, v in measured.speed.items() if k != "surrogate"
            )
            + " (surrogate / exact: "
            + ", ".join(
                f"{measured.speed['surrogate'] / v:.2f}"
                for k, v in measured.speed.items()
                if k != "surrogate"
            )
            + ")"
        )
    print("check sag RMSE: mm, the largest of the cables, against the checking split's sag")
    print("prediction speed (best of 3, 20,000 poses; exact IK on 2,000):")
    print("\n".join(speeds))
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
