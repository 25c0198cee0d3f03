"""Benchmark: inverse kinematics of a rigid platform (the ``cogiro`` preset) against per-pose scipy.

Both sides solve the same equations: the 6 x 8 wrench matrix [u_i; (R b_i) x u_i] of each pose,
Irvine's elastic catenary per cable. The baselines, one pose at a time, in this process:

- decoupled: the least-sum tensions by HiGHS (``linprog``; without the least-norm tie-break,
  which only makes the baseline cheaper), then ``fsolve`` on the two catenary equations of each
  cable with H_i = t_i d_i / |A_i - B_i|;
- coupled: SLSQP over the horizontal forces H (least sum of the tensions at the platform),
  subject to the six equations of force and moment balance, each catenary by ``fsolve``.

Baselines run on a subset and are scaled per pose. Run: ``.venv/bin/python bench/platform_ik.py``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from ik import _catenary_fsolve as _catenary  # bench/ik.py's per-cable fsolve
from scipy.optimize import linprog, minimize

from cdpr import presets
from cdpr.platform import platform_geometry
from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics


def baseline_decoupled(robot: Robot, poses: np.ndarray) -> np.ndarray:
    """Per pose: HiGHS tensions, fsolve per cable. (n, m) unstrained lengths."""
    geometry = platform_geometry(robot, poses)
    matrices, loads = geometry.structure_matrix, geometry.load(robot)
    low, high = (float(v) for v in robot.tension_limits)
    w, inv_ea = robot.weight_per_length, robot.inverse_stiffness
    m = robot.n_cables
    out = np.full((poses.shape[0], m), np.nan)
    for p in range(poses.shape[0]):
        lp = linprog(
            np.ones(m), A_eq=matrices[p], b_eq=-loads[p], bounds=[(low, high)] * m, method="highs"
        )
        if lp.status != 0:
            continue
        for i in range(m):
            d = geometry.horizontal_distance[p, i]
            H = lp.x[i] * d / geometry.chord_length[p, i]
            out[p, i] = _catenary(H, d, geometry.height[p, i], w[i], inv_ea[i])[1]
    return out


def baseline_coupled(robot: Robot, poses: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Per pose: SLSQP on the least sum of tensions at B_i subject to exact force and moment
    balance, from the decoupled H (``starts``). (n, m) unstrained lengths."""
    geometry = platform_geometry(robot, poses)
    loads = geometry.load(robot)
    w, inv_ea = robot.weight_per_length, robot.inverse_stiffness
    low, high = (float(v) for v in robot.tension_limits)
    m = robot.n_cables
    out = np.full((poses.shape[0], m), np.nan)
    for p in range(poses.shape[0]):
        d, h = geometry.horizontal_distance[p], geometry.height[p]
        e, arms = geometry.horizontal_unit[p], geometry.arms[p]

        def cables(H: np.ndarray, d: np.ndarray = d, h: np.ndarray = h) -> np.ndarray:
            return np.array([_catenary(H[i], d[i], h[i], w[i], inv_ea[i]) for i in range(m)])

        def forces(H: np.ndarray, e: np.ndarray = e) -> np.ndarray:
            state = cables(H)
            up = state[:, 0] - w * state[:, 1]
            return H[:, None] * e + up[:, None] * np.array([0.0, 0.0, 1.0])

        def balance(H: np.ndarray, arms: np.ndarray = arms, load: np.ndarray = loads[p]):
            f = forces(H)
            return np.concatenate([f.sum(axis=0), np.cross(arms, f).sum(axis=0)]) + load

        result = minimize(
            lambda H: float(np.linalg.norm(forces(H), axis=1).sum()),
            starts[p],
            method="SLSQP",
            bounds=[(1e-3, high)] * m,
            constraints=[
                {"type": "eq", "fun": balance},
                {"type": "ineq", "fun": lambda H: np.linalg.norm(forces(H), axis=1) - low},
            ],
            options={"ftol": 1e-10, "maxiter": 200},
        )
        out[p] = cables(result.x)[:, 1]
    return out


def _seconds(func) -> float:
    start = time.perf_counter()
    func()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=100_000)
    parser.add_argument("--baseline-poses", type=int, default=200)
    parser.add_argument("--coupled-baseline-poses", type=int, default=5)
    parser.add_argument("--tilt", type=float, default=0.1, help="largest |angle|, rad")
    args = parser.parse_args()

    robot = presets.cogiro()
    assert robot.workspace_box is not None
    rng = np.random.default_rng(7)
    poses = np.concatenate(
        [
            rng.uniform(*robot.workspace_box, size=(args.poses, 3)),
            rng.uniform(-args.tilt, args.tilt, size=(args.poses, 3)),
        ],
        axis=1,
    )
    machine = platform.processor() or platform.machine()
    print(
        f"machine: {machine}, {os.cpu_count()} cores, python {platform.python_version()}, "
        f"numpy {np.__version__}, load {os.getloadavg()[0]:.1f}"
    )
    print(f"cogiro, {args.poses:,} poses, angles within +-{args.tilt} rad, tension_method lp")
    print(f"{'case':12s} {'poses/s':>10s} {'baseline/s':>11s} {'ratio':>7s}")
    for statics in ("decoupled", "coupled"):
        result = None

        def vectorised(statics: str = statics) -> None:
            nonlocal result
            result = inverse_kinematics(robot, poses, tension_method="lp", statics=statics)

        seconds = min(_seconds(vectorised) for _ in range(2))
        assert result is not None
        if statics == "decoupled":
            subset = poses[: args.baseline_poses]
            base = _seconds(lambda subset=subset: baseline_decoupled(robot, subset))
            reference = baseline_decoupled(robot, subset)
        else:
            subset = poses[: args.coupled_baseline_poses]
            starts = inverse_kinematics(robot, subset, statics="decoupled").horizontal_tension
            base = _seconds(
                lambda subset=subset, starts=starts: baseline_coupled(robot, subset, starts)
            )
            reference = baseline_coupled(robot, subset, starts)
        rate, base_rate = args.poses / seconds, subset.shape[0] / base
        agreement = np.nanmax(np.abs(reference - result.cable_length[: subset.shape[0]]))
        print(
            f"{statics:12s} {rate:10,.0f} {base_rate:11,.2f} {rate / base_rate:7,.0f}   "
            f"(ok {np.mean(result.ok):.4f}, max |L0 - baseline L0| {agreement:.1e} m, "
            f"load {os.getloadavg()[0]:.1f})"
        )


if __name__ == "__main__":
    main()
