"""What a solve costs: estimated seconds of one call of the inverse and forward kinematics.

The service admits work to its bounded compute pool by these estimates, and runs work
estimated under its inline threshold on the event loop; jobs and reports size their work by
them. The constants are calibrated by ``bench/solve_cost.py`` (its figures and machine load:
docs/benchmarks.md) and taken on the high side of the measured cost.

- :func:`estimate_ik_seconds`: a fixed per-call cost plus poses x a per-pose cost that depends
  on the statics and on whether the robot is redundant (more than four cables). Four cables
  are solved in closed form, vectorised; more cables go to HiGHS one pose at a time, whose
  per-call cost dominates whatever m; their coupled statics take a QP per linearisation step
  and SLSQP fallbacks, bounded by the core's step and iteration budgets, and grow with
  sqrt(m / 8).
- :func:`estimate_fk_seconds`: the same per-call cost plus sets x cables (one vectorised Newton
  solve whose Schur system is linear in the cable count).
"""

from __future__ import annotations

PER_CALL_SECONDS = 5e-4
# (kind, more than 4 cables) -> seconds per pose; kind is "straight" for the straight cable
# model, else the statics.
_IK_PER_POSE = {
    ("straight", False): 2e-6,
    ("straight", True): 6e-3,
    ("decoupled", False): 5e-6,
    ("decoupled", True): 6e-3,
    ("coupled", False): 1.5e-4,
    ("coupled", True): 0.4,
}
_FK_PER_SET_CABLE = 5e-6


def estimate_ik_seconds(n_poses: int, n_cables: int, cable_model: str, statics: str) -> float:
    """Estimated seconds of one ``cdpr.statics.inverse_kinematics`` call of ``n_poses`` poses
    (on the high side: a coupled pose of many cables varies tenfold)."""
    kind = "straight" if cable_model == "straight" else statics
    redundant = n_cables > 4
    per_pose = _IK_PER_POSE[(kind, redundant)]
    if not redundant:
        scale = n_cables / 4
    elif kind == "coupled":
        scale = (n_cables / 8) ** 0.5
    else:
        scale = 1.0
    return PER_CALL_SECONDS + n_poses * per_pose * scale


def estimate_fk_seconds(n_sets: int, n_cables: int) -> float:
    """Estimated seconds of one ``cdpr.forward.forward_kinematics`` call of ``n_sets`` sets of
    cable lengths."""
    return PER_CALL_SECONDS + n_sets * n_cables * _FK_PER_SET_CABLE
