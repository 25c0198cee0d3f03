"""Benchmark: forward kinematics of a platform robot against per-pose fsolve, same process.

Lengths: the unstrained lengths of feasible poses of the ``cogiro`` preset (positions uniform in
its box, roll, pitch and yaw uniform in +-0.2 rad, seed 7) from the coupled statics (the answer
is the pose itself) and from the decoupled statics (what the positioning error solves). The
vectorised solver (``cdpr.forward.forward_kinematics``) is timed on all of them (best of 3); the
baseline is the independent reference of the tests (``tests/cdpr/platform/reference_forward``):
``fsolve`` on the same 6 + 2m equations per pose from its own straight-cable least-squares start
(``least_squares``), on a subset. Prints poses/s, the ratio and how far the answers are apart.

Run: ``.venv/bin/python -m bench.platform_fk [--poses N] [--baseline N]`` from the repository
(as a module: the tests' reference is imported from ``tests``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from cdpr import presets
from cdpr.forward import forward_kinematics
from cdpr.platform.pose import orientation_error, rotation_matrices
from cdpr.statics import inverse_kinematics
from tests.cdpr.platform.reference_forward import forward as reference_forward


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--poses", type=int, default=20_000)
    parser.add_argument("--baseline", type=int, default=40)
    args = parser.parse_args()
    robot = presets.cogiro()
    rng = np.random.default_rng(7)
    low, high = robot.workspace_box
    n = args.poses
    poses = np.concatenate(
        [low + (high - low) * rng.random((n, 3)), rng.uniform(-0.2, 0.2, (n, 3))], axis=1
    )
    print(f"load average {os.getloadavg()[0]:.2f}, {n} cogiro poses")
    for statics in ("coupled", "decoupled"):
        ik = inverse_kinematics(robot, poses, cable_model="catenary", statics=statics)
        lengths = ik.cable_length[ik.ok]
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            fk = forward_kinematics(robot, lengths)
            best = min(best, time.perf_counter() - start)
        fast = lengths.shape[0] / best
        subset = lengths[: args.baseline]
        start = time.perf_counter()
        reference = [reference_forward(robot, row) for row in subset]
        slow = subset.shape[0] / (time.perf_counter() - start)
        ref = np.array([pose for pose, _ in reference])
        converged = np.array([ok for _, ok in reference])
        both = converged & fk.ok[: subset.shape[0]]
        position = np.abs(ref[both, :3] - fk.poses[: subset.shape[0]][both, :3]).max()
        angle = orientation_error(
            rotation_matrices(ref[both, 3:]),
            rotation_matrices(fk.poses[: subset.shape[0]][both, 3:]),
        ).max()
        print(
            f"{statics} lengths: {lengths.shape[0]} rows, vectorised {fast:,.0f} poses/s "
            f"({np.mean(fk.ok):.4%} ok), fsolve {slow:,.1f} poses/s "
            f"({converged.mean():.0%} converged), ratio {fast / slow:,.0f}x; "
            f"apart: {position:.1e} m, {angle:.1e} rad"
        )
    ik = inverse_kinematics(robot, poses[:1], cable_model="catenary", statics="coupled")
    best = np.inf
    for _ in range(50):
        start = time.perf_counter()
        forward_kinematics(robot, ik.cable_length)
        best = min(best, time.perf_counter() - start)
    print(f"one pose per call: {best * 1e6:,.0f} us")


if __name__ == "__main__":
    main()
