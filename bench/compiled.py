"""Benchmark: the compiled kernels (cdpr.compiled) against the per-pose scipy pipelines and the
numpy reference, side by side in one process (issue 20's targets).

- one-pose exact decoupled IK (``paper``, ``lp``): ``inverse_kinematics(robot, pose)`` against
  the per-pose scipy pipeline of bench/ik.py (HiGHS ``linprog`` for the tensions, then ``fsolve``
  on each cable's two catenary equations); target >= 100x;
- one-pose forward kinematics (``paper``, coupled lengths): ``forward_kinematics(robot, L0)``
  against ``fsolve`` on the same 3 + 2m equations (bench/fk.py's baseline); target >= 50x;
- surrogate prediction (a 27-rule Gaussian ANFIS of the four sags, ``ANFIS.predict``) against
  the exact decoupled IK, at one pose and at 100,000 poses; target >= 10x;
- the numpy reference (``CDPR_COMPILED=0``'s path) on the same calls, and 100,000-pose batches.

The machine is shared: every ratio is the median of rounds in which the two sides run one
after the other on the same poses, so that both see the same load, each side timed the same
way (the best of 5 short runs, the least disturbed by other processes). Compile times are measured
in fresh processes (cold: an empty numba cache; warm: loaded from it).

Run: ``.venv/bin/python bench/compiled.py [--rounds N] [--skip-compile]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fk import baseline as fk_baseline
from ik import baseline_decoupled

from cdpr import compiled, presets
from cdpr.anfis import ANFIS
from cdpr.forward import forward_kinematics
from cdpr.statics import inverse_kinematics
from cdpr.workspace import sample_workspace


def per_call(call: Callable[[object], object], items: list, budget: float = 0.05) -> float:
    """Best seconds per item of calling ``call`` on each of ``items`` in turn (5 runs, each
    repeated for about ``budget`` seconds: short runs, so that the best one is the least
    disturbed by the other processes of a shared machine)."""
    start = time.perf_counter()
    for item in items:
        call(item)
    once = max(time.perf_counter() - start, 1e-7)
    repeats = max(1, int(budget / once))
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            for item in items:
                call(item)
        best = min(best, (time.perf_counter() - start) / repeats)
    return best / len(items)


def side_by_side(
    fast: Callable[[object], object],
    slow: Callable[[object], object],
    items: list,
    slow_items: list,
    rounds: int,
) -> tuple[float, float, float]:
    """(median fast seconds per item, median slow, median of the per-round ratios), both
    sides timed the same way."""
    fasts, slows, ratios = [], [], []
    for _ in range(rounds):
        s = per_call(slow, slow_items)
        f = per_call(fast, items)
        fasts.append(f)
        slows.append(s)
        ratios.append(s / f)
    return statistics.median(fasts), statistics.median(slows), statistics.median(ratios)


def reference(call: Callable[[object], object]) -> Callable[[object], object]:
    """``call`` on the numpy reference path."""

    def run(item: object) -> object:
        with compiled.use_compiled(False):
            return call(item)

    return run


def us(seconds: float) -> str:
    return f"{seconds * 1e6:10.2f} us"


def compile_times() -> None:
    """Import and first-call times in fresh processes: cold (empty cache) and warm (cached)."""
    code = (
        "import time; t0 = time.perf_counter(); import cdpr.statics, cdpr.compiled; "
        "t1 = time.perf_counter(); from cdpr import compiled; w = compiled.warm(); "
        "t2 = time.perf_counter(); from cdpr import presets; from cdpr.statics import "
        "inverse_kinematics as ik; t3 = time.perf_counter(); ik(presets.paper(), [0, 0, 1]); "
        "t4 = time.perf_counter(); "
        "print(f'{t1 - t0:.3f} {w:.3f} {(t4 - t3) * 1e3:.3f}')"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold cache", "warm cache"):
            out = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            ).stdout.split()
            print(
                f"  {label}: import cdpr.statics {float(out[0]):.2f} s, compiled.warm() "
                f"(every kernel) {float(out[1]):.2f} s, then a one-pose IK {float(out[2]):.2f} ms"
            )


def surrogate(robot) -> ANFIS:
    """A 27-rule Gaussian ANFIS of the four sags (few epochs: its speed does not depend on them)."""
    data = sample_workspace(robot, 2_000, seed=1, sampling="uniform")
    return ANFIS(mfs_per_input=3, mf_type="gauss", epochs=5).fit(data.points, data.ik.sag_length)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--poses", type=int, default=100_000)
    parser.add_argument("--skip-compile", action="store_true")
    args = parser.parse_args()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, python "
        f"{platform.python_version()}, numpy {np.__version__}; load average {load} (shared)"
    )
    robot = presets.paper()
    compiled.warm()
    poses = sample_workspace(
        robot, args.poses, sampling="uniform", seed=7, cable_model="straight"
    ).points
    singles = [poses[i] for i in range(50)]

    print("\n== one-pose exact decoupled IK (paper, lp), per call")

    def exact(pose: object) -> object:
        return inverse_kinematics(robot, pose)

    fast, slow, ratio = side_by_side(
        exact, lambda p: baseline_decoupled(robot, p[None], "lp"), singles, singles[:10],
        args.rounds,
    )  # fmt: skip
    print(f"  compiled {us(fast)}   scipy HiGHS + fsolve {us(slow)}   ratio {ratio:8.1f}x")
    fast_ref, _, ratio_ref = side_by_side(exact, reference(exact), singles, singles, args.rounds)
    print(f"  compiled {us(fast_ref)}   numpy reference {us(fast_ref * ratio_ref)}   "
          f"ratio {ratio_ref:8.1f}x")  # fmt: skip

    print(f"\n== {args.poses:,}-pose batch of exact decoupled IK, per pose")
    batch, batch_ref, ratio_batch = side_by_side(
        lambda P: inverse_kinematics(robot, P), reference(lambda P: inverse_kinematics(robot, P)),
        [poses], [poses], args.rounds,
    )  # fmt: skip
    print(
        f"  compiled {us(batch / args.poses)}   numpy reference {us(batch_ref / args.poses)}   "
        f"ratio {ratio_batch:8.1f}x"
    )

    print("\n== one-pose forward kinematics (paper, lengths of the coupled statics), per call")
    fk_poses = sample_workspace(
        robot, 200, sampling="uniform", seed=7, cable_model="catenary", statics="coupled"
    ).points
    lengths = inverse_kinematics(robot, fk_poses, statics="coupled").cable_length
    rows = [lengths[i] for i in range(50)]

    def fk(row: object) -> object:
        return forward_kinematics(robot, row)

    fast, slow, ratio = side_by_side(
        fk, lambda L: fk_baseline(robot, L[None]), rows, rows[:10], args.rounds
    )
    print(f"  compiled {us(fast)}   fsolve {us(slow)}   ratio {ratio:8.1f}x")
    fast_ref, _, ratio_ref = side_by_side(fk, reference(fk), rows, rows, args.rounds)
    print(f"  compiled {us(fast_ref)}   numpy reference {us(fast_ref * ratio_ref)}   "
          f"ratio {ratio_ref:8.1f}x")  # fmt: skip

    print("\n== surrogate (27 rules gauss, 4 sags) against the exact decoupled IK")
    model = surrogate(robot)
    for n in (1, args.poses):
        X = poses[:n]
        items = [X] if n > 1 else singles
        predict, ik_time, ratio = side_by_side(
            model.predict, lambda P: inverse_kinematics(robot, P), items, items, args.rounds
        )
        ref_predict, ref_ik, ratio_ref = side_by_side(
            reference(model.predict), reference(lambda P: inverse_kinematics(robot, P)), items,
            items, args.rounds,
        )  # fmt: skip
        print(
            f"  {n:>7,} poses, per pose: compiled: predict {us(predict / n)}  exact IK "
            f"{us(ik_time / n)}  IK / predict {ratio:6.1f}x;  numpy reference: predict "
            f"{us(ref_predict / n)}  exact IK {us(ref_ik / n)}  IK / predict {ratio_ref:6.1f}x"
        )

    if not args.skip_compile:
        print("\n== compile time, fresh processes")
        compile_times()
    print(f"\nload average at the end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
