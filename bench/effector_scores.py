"""Positioning error at the end effector of surrogates of `paper`, as the registry scores them
(``service.models.scoring.score``), and of the robot's physics report
(``service.robots.report.physics_report``): the figures of docs/api.md (Scores at the end
effector; Physics report), with the time each took.

Data: ``cdpr.workspace.sample_workspace`` of 3,998 (training, Sobol seed 1) and 1,001 (checking,
seed 2) feasible points, decoupled statics; the poses scored are the checking points.

Run: ``python bench/effector_scores.py``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# On the import path: the repository root (tests/ helpers).
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import platform  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

from cdpr import presets  # noqa: E402
from cdpr.anfis import ANFIS  # noqa: E402
from cdpr.robot import Cable, Robot  # noqa: E402
from cdpr.workspace import sample_workspace  # noqa: E402
from service.models.scoring import score  # noqa: E402
from service.robots.report import compute_report  # noqa: E402

CASES: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("default (3 gbell, 10 epochs), lp", "lp", {}),
    ("default, min_norm", "min_norm", {}),
    ("README's (3 gauss, 100 epochs), min_norm", "min_norm", {"mf_type": "gauss", "epochs": 100}),
)


def mm(value: float | None) -> str:
    return "–" if value is None else f"{value * 1e3:.2f}"


def main() -> None:
    print(f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cpus;")
    print(f"load: {os.getloadavg()} (shared machine)")
    robot = presets.paper()
    print("\n| training | check poses | closed curve | Table II | gate | fit s | score s |")
    print("|---|---|---|---|---|---|---|")
    for label, tension_method, anfis in CASES:
        train = sample_workspace(
            robot, 3998, sampling="sobol", seed=1, tension_method=tension_method
        )
        check = sample_workspace(
            robot, 1001, sampling="sobol", seed=2, tension_method=tension_method
        )
        started = time.perf_counter()
        model = ANFIS(**anfis).fit(
            train.points, train.ik.sag_length, X_check=check.points, y_check=check.ik.sag_length
        )
        fitted = time.perf_counter() - started
        scored = score(
            robot,
            model,
            physics={
                "cable_model": "catenary",
                "tension_method": tension_method,
                "statics": "decoupled",
            },
            default_statics="decoupled",
            poses=check.points,
            poses_source="check_split",
        )
        cells = []
        for where in (
            scored["poses"],
            scored["paths"]["closed_curve"],
            scored["paths"]["table_ii"],
        ):
            cells.append(
                " / ".join(mm(where[m]["max"]) for m in ("surrogate", "straight", "exact"))
            )
        gate = scored["gate"]
        verdict = (
            f"worse ({gate['by']} on {gate['on']})" if gate["worse_than_straight"] else "no worse"
        )
        print(
            f"| {label} | {' | '.join(cells)} | {verdict} | {fitted:.1f} "
            f"| {scored['seconds']:.2f} |"
        )
    heavy = Robot(
        name="heavy",
        anchors=[[9, 7, 9], [-9, 7, 9], [-9, -7, 9], [9, -7, 9]],
        cable=Cable(linear_density=0.35),
        tension_limits=[100, 5000],
        end_effector_mass=12,
    )
    print("\n| robot | straight max / p99 | decoupled max / p99 | default statics | report s |")
    print("|---|---|---|---|---|")
    for name, rig in (("paper", robot), ("heavy-cable rig (issue 19)", heavy)):
        report = compute_report(rig)
        errors = report["position_error"]
        pairs = [
            f"{mm(errors[m]['max'])} / {mm(errors[m]['p99'])}" for m in ("straight", "decoupled")
        ]
        print(
            f"| {name} | {' | '.join(pairs)} | {report['recommended_statics']} "
            f"| {report['seconds']:.3f} |"
        )


if __name__ == "__main__":
    main()
