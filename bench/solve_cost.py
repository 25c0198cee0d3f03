"""Cost of one inverse kinematics pose against the cable count and the statics, and of one
forward kinematics set against the cable count: the calibration of the compute pool's cost
estimates (cdpr.costs.estimate_ik_seconds, estimate_fk_seconds).

For m = 4, 8, 16, 32 cables (m = 4: the `paper` robot; more: anchors on a ring over the same
8 x 8 x 4 m frame, and for the coupled statics also anchors at random, the slow case of issue
15) and each of the straight model, decoupled and coupled catenary statics, poses drawn in the
paper's workspace box are solved in one call and timed. Printed per line: seconds per pose, the
estimate, measured / estimate (the estimate should be >= the typical measured cost), and the
cost as a multiple of the baseline, the decoupled catenary on `paper`, measured in the same run
(speeds vary several-fold on this shared machine; the ratios are what carries over). Then
``forward_kinematics`` of the lengths of the feasible poses (m = 4, 8, 16), the same columns.

BLAS threads are pinned to one, as in the service. Run: ``python bench/solve_cost.py
[--quick]``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# bench/http_routes.py would shadow the standard library's http (starlette imports it): run with the
# repository, not this folder, on the path.
_here = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
sys.path.insert(0, str(_here.parent))

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from cdpr import presets  # noqa: E402
from cdpr.costs import estimate_fk_seconds, estimate_ik_seconds  # noqa: E402
from cdpr.forward import forward_kinematics  # noqa: E402
from cdpr.robot import Robot  # noqa: E402
from cdpr.statics import inverse_kinematics  # noqa: E402


def ring(m: int) -> Robot:
    angles = 2 * np.pi * (np.arange(m) + 0.5) / m
    anchors = np.column_stack([5.6 * np.cos(angles), 5.6 * np.sin(angles), np.full(m, 4.0)])
    return presets.paper().with_changes(name=f"ring-{m}", anchors=anchors)


def scattered(m: int, seed: int = 1) -> Robot:
    rng = np.random.default_rng(seed)
    anchors = np.column_stack(
        [rng.uniform(-4, 4, m), rng.uniform(-4, 4, m), rng.uniform(3.5, 4.5, m)]
    )
    return presets.paper().with_changes(name=f"scattered-{m}", anchors=anchors, workspace_box=None)


def poses(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(0.5, 3.0, n)])


def seconds_per_pose(
    robot: Robot, points: np.ndarray, cable_model: str, statics: str, repeats: int
) -> tuple[float, dict[str, int]]:
    best = np.inf
    counts: dict[str, int] = {}
    for _ in range(repeats):
        start = time.perf_counter()
        result = inverse_kinematics(robot, points, cable_model=cable_model, statics=statics)
        best = min(best, time.perf_counter() - start)
        values, numbers = np.unique(result.status, return_counts=True)
        counts = {str(v): int(c) for v, c in zip(values, numbers, strict=True)}
    return best / len(points), counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer poses, one repeat")
    args = parser.parse_args()
    repeats = 1 if args.quick else 3
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
        f"load average {os.getloadavg()[0]:.2f} at start"
    )
    inverse_kinematics(presets.paper(), poses(16))  # imports, first-call costs
    baseline, _ = seconds_per_pose(presets.paper(), poses(20_000), "catenary", "decoupled", repeats)
    print(f"baseline: paper, catenary, decoupled: {baseline * 1e6:.2f} us per pose\n")
    header = (
        f"{'robot':<14} {'m':>3} {'model':<22} {'poses':>6} {'s/pose':>10} "
        f"{'estimate':>10} {'meas/est':>8} {'x baseline':>11}  statuses"
    )
    print(header)
    print("-" * len(header))
    cases: list[tuple[Robot, str, str, int]] = []
    for m in (4, 8, 16, 32):
        robot = presets.paper() if m == 4 else ring(m)
        cheap = 20_000 if m == 4 else 400
        cases += [
            (robot, "straight", "decoupled", cheap),
            (robot, "catenary", "decoupled", cheap),
            (robot, "catenary", "coupled", 2000 if m == 4 else (40 if m <= 8 else 8)),
        ]
    cases += [(scattered(m), "catenary", "coupled", 4 if m <= 16 else 3) for m in (16, 32)]
    for robot, cable_model, statics, n in cases:
        if args.quick:
            n = max(2, n // 4)
        points = poses(n, seed=1)
        measured, counts = seconds_per_pose(
            robot,
            points,
            cable_model,
            statics,
            1 if statics == "coupled" and robot.n_cables > 4 else repeats,
        )
        estimate = estimate_ik_seconds(1, robot.n_cables, cable_model, statics)
        model = f"{cable_model}/{statics}" if cable_model == "catenary" else "straight"
        print(
            f"{robot.name:<14} {robot.n_cables:>3} {model:<22} {n:>6} {measured:>10.2e} "
            f"{estimate:>10.2e} {measured / estimate:>8.2f} {measured / baseline:>11.0f}  "
            f"{counts}"
        )
    print("\nforward kinematics (the lengths of the feasible decoupled poses), seconds per set")
    for m in (4, 8, 16):
        robot = presets.paper() if m == 4 else ring(m)
        ik = inverse_kinematics(robot, poses(500 if args.quick else 2000, seed=1))
        lengths = ik.cable_length[ik.ok]
        forward_kinematics(robot, lengths[:8])  # first-call costs
        best = np.inf
        for _ in range(repeats):
            start = time.perf_counter()
            fk = forward_kinematics(robot, lengths)
            best = min(best, time.perf_counter() - start)
        measured = best / len(lengths)
        estimate = estimate_fk_seconds(len(lengths), m) / len(lengths)  # per set, this call
        print(
            f"{robot.name:<14} {m:>3} {'fk':<22} {len(lengths):>6} {measured:>10.2e} "
            f"{estimate:>10.2e} {measured / estimate:>8.2f} {measured / baseline:>11.0f}  "
            f"ok {float(np.mean(fk.ok)):.3f}"
        )
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
