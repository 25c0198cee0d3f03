"""Cost of what the IK answer adds after the solve (cdpr.reasons: the floor check, a reason per
pose not ok, the batch hints, and the stretch/sag split) as a ratio to the solve itself,
measured in the same process and run: ``paper`` (inextensible) and ``paper-elastic``, 20,000
poses drawn in the paper's workspace box, decoupled catenary statics, best of 5.

Run: ``python bench/reasons_cost.py``. Prints the machine, its load and one line per robot.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

_here = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
sys.path.insert(0, str(_here.parent))

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from cdpr import presets  # noqa: E402
from cdpr.reasons import ik_reasons, split_sag, unit_hints  # noqa: E402
from cdpr.statics import inverse_kinematics  # noqa: E402

N_POSES = 20_000


def best(call: Callable[[], object], repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    rng = np.random.default_rng(1)
    for robot in (presets.paper(), presets.paper_elastic()):
        poses = rng.uniform([-3.5, -3.5, 0.2], [3.5, 3.5, 3.0], (N_POSES, 3))
        result = inverse_kinematics(robot, poses)
        solve = best(lambda: inverse_kinematics(robot, poses))  # noqa: B023
        reasons = best(lambda: unit_hints(robot, poses, ik_reasons(robot, result)[1]))  # noqa: B023
        split = best(lambda: split_sag(robot, result))  # noqa: B023
        print(
            f"{robot.name:14s} {N_POSES} poses: solve {solve * 1e3:7.1f} ms, reasons + hints "
            f"{reasons / solve:.3f} x the solve, stretch/sag split {split / solve:.3f} x"
        )


if __name__ == "__main__":
    main()
