"""Benchmark: vectorised inverse kinematics against the per-pose scipy pipeline, same process.

The baseline is what the paper's method costs when written pose by pose with scipy: the tension
distribution by HiGHS (dual simplex for ``lp``, SLSQP for ``min_norm``), then ``fsolve`` on the
two catenary equations of each cable (the paper uses trust-region dogleg, fsolve's MINPACK hybrd
is the same family). For ``coupled`` the baseline is SLSQP on the exact statics with an fsolve
catenary per cable. Baselines run on a subset and are scaled per pose.

Run: ``.venv/bin/python bench/ik.py`` (or ``make bench``). Prints poses/s, the ratio to the
baseline and the peak memory of a 100,000-pose call.
"""

from __future__ import annotations

import argparse
import platform
import time
import tracemalloc

import numpy as np
from scipy.optimize import fsolve, linprog, minimize

from cdpr import presets
from cdpr.geometry import cable_geometry
from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics
from cdpr.workspace import sample_workspace


def _catenary_fsolve(H: float, d: float, h: float, w: float, inv_ea: float) -> tuple[float, float]:
    def equations(x: np.ndarray) -> list[float]:
        V, L0 = x
        Vb = V - w * L0
        return [
            H * L0 * inv_ea + H / w * (np.arcsinh(V / H) - np.arcsinh(Vb / H)) - d,
            (V * L0 - 0.5 * w * L0 * L0) * inv_ea + (np.hypot(H, V) - np.hypot(H, Vb)) / w - h,
        ]

    chord = float(np.hypot(d, h))
    V0 = H * h / d + 0.5 * w * chord
    V, L0 = fsolve(equations, [V0, chord], xtol=1e-12)
    return float(V), float(L0)


def baseline_decoupled(robot: Robot, poses: np.ndarray, method: str) -> np.ndarray:
    """Per pose: tensions by scipy, then fsolve per cable. Returns (n, m) cable lengths."""
    geometry = cable_geometry(robot, poses)
    low, high = robot.tension_limits
    m = robot.n_cables
    out = np.full((poses.shape[0], m), np.nan)
    w = robot.weight_per_length
    inv_ea = robot.inverse_stiffness
    for p in range(poses.shape[0]):
        U = geometry.structure_matrix[p]
        if method == "lp":
            res = linprog(
                np.ones(m), A_eq=U, b_eq=-robot.wrench, bounds=[(low, high)] * m, method="highs-ds"
            )
            tau = res.x
        else:
            res = minimize(
                lambda t: 0.5 * t @ t,
                np.full(m, 0.5 * (low + high)),
                jac=lambda t: t,
                method="SLSQP",
                bounds=[(low, high)] * m,
                constraints=[
                    {
                        "type": "eq",
                        "fun": lambda t, U=U: U @ t + robot.wrench,
                        "jac": lambda t, U=U: U,
                    }
                ],
                options={"ftol": 1e-12},
            )
            tau = res.x
        for i in range(m):
            d = geometry.horizontal_distance[p, i]
            H = tau[i] * d / geometry.chord_length[p, i]
            out[p, i] = _catenary_fsolve(H, d, geometry.height[p, i], w[i], inv_ea[i])[1]
    return out


def baseline_coupled(robot: Robot, poses: np.ndarray) -> np.ndarray:
    """Per pose: SLSQP on sum of end tensions subject to exact catenary equilibrium."""
    geometry = cable_geometry(robot, poses)
    m = robot.n_cables
    w = robot.weight_per_length
    inv_ea = robot.inverse_stiffness
    low, high = robot.tension_limits
    out = np.full((poses.shape[0], m), np.nan)
    for p in range(poses.shape[0]):
        d, h, e = geometry.horizontal_distance[p], geometry.height[p], geometry.horizontal_unit[p]

        def cables(H: np.ndarray, d=d, h=h) -> tuple[np.ndarray, np.ndarray]:
            sol = [_catenary_fsolve(H[i], d[i], h[i], w[i], inv_ea[i]) for i in range(m)]
            return np.array([s[0] for s in sol]), np.array([s[1] for s in sol])

        def effector(H: np.ndarray) -> np.ndarray:
            V, L0 = cables(H)
            return np.hypot(H, V - w * L0)

        def equilibrium(H: np.ndarray, e=e) -> np.ndarray:
            V, L0 = cables(H)
            force = (H[:, None] * e).sum(axis=0) + robot.wrench
            force[2] += np.sum(V - w * L0)
            return force

        start = inverse_kinematics(
            robot, poses[p], cable_model="catenary", tension_method="lp", statics="decoupled"
        ).horizontal_tension[0]
        res = minimize(
            lambda H: effector(H).sum(),
            start,
            method="SLSQP",
            bounds=[(1e-3, high)] * m,
            constraints=[
                {"type": "eq", "fun": equilibrium},
                {"type": "ineq", "fun": lambda H: effector(H) - low},
            ],
            options={"ftol": 1e-10, "maxiter": 200},
        )
        out[p] = cables(res.x)[1]
    return out


def _rate(func, count: int, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - start)
    return count / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=100_000)
    parser.add_argument("--baseline-poses", type=int, default=200)
    parser.add_argument("--coupled-baseline-poses", type=int, default=10)
    args = parser.parse_args()

    machine = platform.processor() or platform.machine()
    print(f"machine: {machine}, python {platform.python_version()}, numpy {np.__version__}")
    cases = [
        ("decoupled/lp/inextensible", presets.paper(), "lp", "decoupled"),
        ("decoupled/min_norm/elastic", presets.paper_elastic(), "min_norm", "decoupled"),
        ("coupled/lp/inextensible", presets.paper(), "lp", "coupled"),
    ]
    print(f"{'case':30s} {'poses/s':>12s} {'baseline/s':>12s} {'ratio':>8s} {'peak MB':>8s}")
    for name, robot, method, statics in cases:
        poses = sample_workspace(
            robot,
            args.poses,
            sampling="uniform",
            seed=7,
            cable_model="straight",
            tension_method=method,
        ).points

        def vectorised(robot=robot, poses=poses, method=method, statics=statics):
            return inverse_kinematics(
                robot, poses, cable_model="catenary", tension_method=method, statics=statics
            )

        rate = _rate(vectorised, args.poses)
        tracemalloc.start()
        result = vectorised()
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        if statics == "coupled":
            subset = poses[: args.coupled_baseline_poses]
            base_rate = _rate(
                lambda subset=subset, robot=robot: baseline_coupled(robot, subset),
                subset.shape[0],
                repeat=1,
            )
            reference = baseline_coupled(robot, subset)
        else:
            subset = poses[: args.baseline_poses]
            base_rate = _rate(
                lambda subset=subset, robot=robot, method=method: baseline_decoupled(
                    robot, subset, method
                ),
                subset.shape[0],
                repeat=1,
            )
            reference = baseline_decoupled(robot, subset, method)
        agreement = np.nanmax(np.abs(reference - result.cable_length[: subset.shape[0]]))
        ok = float(np.mean(result.ok))
        print(
            f"{name:30s} {rate:12,.0f} {base_rate:12,.1f} {rate / base_rate:8,.0f} "
            f"{peak / 2**20:8.0f}   (ok {ok:.4f}, max |L0 - baseline L0| {agreement:.1e} m)"
        )


if __name__ == "__main__":
    main()
