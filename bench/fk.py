"""Benchmark: vectorised forward kinematics against fsolve on the same equations, same process.

Lengths: the unstrained lengths L0 of 100,000 feasible poses of the ``paper`` robot (uniform in
its box, seed 7), from the coupled statics (``lp``: the answer is the pose itself) and from the
seed paper's decoupled statics (what the positioning error solves). The baseline solves the same
3 + 2m equations in (P, H_i, V_i) pose by pose with ``scipy.optimize.fsolve`` (MINPACK hybrd,
finite-difference Jacobian), from the straight-cable least-squares pose (``least_squares``) with
the least-norm straight tensions there and each cable's V from its catenary for that H; on a
subset, scaled per pose. Also: one pose per call (latency), and the block size.

Run: ``.venv/bin/python bench/fk.py`` (or ``make bench``). Prints poses/s, the ratio to the
baseline, the latency of a one-pose call and how far the answers are apart.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from scipy.optimize import fsolve, least_squares

from cdpr import catenary, forward, presets
from cdpr.forward import forward_kinematics
from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics
from cdpr.workspace import sample_workspace


def _equations(robot: Robot, L0: np.ndarray):
    """The 3 + 2m residuals of forward kinematics, unknowns scaled to order one."""
    anchors = robot.anchors
    w = robot.weight_per_length
    inv_ea = robot.inverse_stiffness
    wrench = robot.wrench
    m = robot.n_cables
    force = float(np.linalg.norm(wrench))
    length = float(np.max(L0))

    def residual(x: np.ndarray) -> np.ndarray:
        P, H, V = x[:3], x[3 : 3 + m] * force, x[3 + m :] * force
        dx, dy, dz = anchors[:, 0] - P[0], anchors[:, 1] - P[1], anchors[:, 2] - P[2]
        d = np.hypot(dx, dy)
        Vb = V - w * L0
        span = H * L0 * inv_ea + H / w * (np.arcsinh(V / H) - np.arcsinh(Vb / H))
        rise = (V * L0 - 0.5 * w * L0 * L0) * inv_ea + (np.hypot(H, V) - np.hypot(H, Vb)) / w
        balance = np.array([np.sum(H * dx / d), np.sum(H * dy / d), np.sum(Vb)]) + wrench
        return np.concatenate([(span - d) / length, (rise - dz) / length, balance / force])

    return residual, force


def baseline(robot: Robot, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pose: least_squares for the straight pose, then fsolve on the 3 + 2m equations.
    Returns the poses (n, 3) and whether fsolve converged (n,)."""
    anchors = robot.anchors
    w = robot.weight_per_length
    out = np.full((lengths.shape[0], 3), np.nan)
    converged = np.zeros(lengths.shape[0], dtype=bool)
    for p, L0 in enumerate(lengths):
        straight = least_squares(
            lambda P, L0=L0: np.linalg.norm(anchors - P, axis=1) - L0,
            anchors.mean(axis=0) - [0.0, 0.0, 0.5 * float(L0.mean())],
        )
        P = straight.x
        vectors = anchors - P
        chord = np.linalg.norm(vectors, axis=1)
        U = (vectors / chord[:, None]).T
        tau = np.maximum(
            np.linalg.lstsq(U, -robot.wrench, rcond=None)[0],
            0.1 * np.linalg.norm(robot.wrench) / robot.n_cables,
        )
        d = np.hypot(vectors[:, 0], vectors[:, 1])
        H = tau * d / chord
        V, _ = catenary.inextensible_given_horizontal(H, d, vectors[:, 2], w)
        residual, force = _equations(robot, L0)
        x, _info, ier, _msg = fsolve(
            residual, np.concatenate([P, H / force, V / force]), xtol=1e-13, full_output=True
        )
        out[p] = x[:3]
        converged[p] = ier == 1 and np.max(np.abs(residual(x))) < 1e-9
    return out, converged


def _best(func, repeat: int, clock=time.perf_counter) -> float:
    best = np.inf
    for _ in range(repeat):
        start = clock()
        func()
        best = min(best, clock() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=100_000)
    parser.add_argument("--baseline-poses", type=int, default=200)
    args = parser.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"python {platform.python_version()}, numpy {np.__version__}; load average "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    print(
        f"{'lengths':32s} {'poses/s':>10s} {'baseline/s':>11s} {'ratio':>7s} "
        f"{'one pose, wall (CPU)':>21s} {'ok':>7s} {'|P - truth|':>12s} {'|P - fsolve|':>13s} "
        f"{'fsolve ok':>9s}"
    )
    for robot, statics in (
        (presets.paper(), "coupled"),
        (presets.paper(), "decoupled"),
        (presets.paper_elastic(), "coupled"),
    ):
        poses = sample_workspace(
            robot, args.poses, sampling="uniform", seed=7, cable_model="catenary", statics="coupled"
        ).points
        lengths = inverse_kinematics(robot, poses, statics=statics).cable_length

        def vectorised(robot=robot, lengths=lengths):
            return forward_kinematics(robot, lengths)

        rate = args.poses / _best(vectorised, 3)
        result = vectorised()
        single = lengths[:200]

        def one_by_one(robot=robot, single=single):
            return [forward_kinematics(robot, row) for row in single]

        one = _best(one_by_one, 5) / single.shape[0]
        one_cpu = _best(one_by_one, 5, time.process_time) / single.shape[0]
        subset = lengths[: args.baseline_poses]
        start = time.perf_counter()
        reference, fsolve_ok = baseline(robot, subset)
        base_rate = subset.shape[0] / (time.perf_counter() - start)
        both = fsolve_ok & result.ok[: subset.shape[0]]
        apart = np.max(np.abs(reference[both] - result.poses[: subset.shape[0]][both]))
        truth = (
            f"{np.nanmax(np.abs(result.poses - poses)):12.1e}"
            if statics == "coupled"
            else f"{'-':>12s}"
        )
        name = f"{robot.name}, {statics} L0"
        print(
            f"{name:32s} {rate:10,.0f} {base_rate:11,.1f} {rate / base_rate:7,.0f} "
            f"{one * 1e3:6.2f} ms ({one_cpu * 1e3:.2f} CPU) {np.mean(result.ok):7.4f} {truth} "
            f"{apart:13.1e} "
            f"{np.mean(fsolve_ok):9.3f}"
        )
    # how busy the machine is: the one-pose IK call that docs/benchmarks.md timed at 0.40 ms idle
    robot = presets.paper()
    calibration = (
        _best(
            lambda: [inverse_kinematics(robot, [0.5, 1.0, 1.2]) for _ in range(200)],
            5,
            time.process_time,
        )
        / 200
    )
    print(
        f"calibration: one-pose decoupled inverse_kinematics {calibration * 1e3:.2f} ms CPU "
        f"(0.40 ms wall on an idle machine)"
    )
    # block size: poses are independent, blocks keep the (poses x cables) arrays in cache
    lengths = inverse_kinematics(robot, poses, statics="coupled").cable_length
    timings = []
    default = forward.CHUNK_POSES
    for chunk in (2_048, 8_192, 32_768, args.poses):
        forward.CHUNK_POSES = chunk
        seconds = _best(lambda: forward_kinematics(robot, lengths), 3, time.process_time)
        timings.append(f"{chunk:,}: {seconds:.3f} s")
    forward.CHUNK_POSES = default
    print(f"{args.poses:,} poses in blocks of " + ", ".join(timings) + " (CPU)")


if __name__ == "__main__":
    main()
