"""A robot revision's physics report: what each cable model costs at the end effector.

When a revision is registered, a fixed grid of its workspace box (about :data:`SAMPLE_POSES`
nodes; a box derived from the anchors when it has none) is solved by the seed's decoupled
statics (lp tensions); at the nodes it solves (its workspace), the positioning error of the
straight cables and of the decoupled statics is measured against the exact coupled statics
(:func:`cdpr.positioning.positioning_error`: the effector settles where the sagging cables put
it). The coupled statics is exact by construction (error 0).

The revision's default ``statics`` follows the report (:func:`recommended_statics`):
``decoupled`` only where its error is small (max at most :data:`SMALL_ERROR`) and well below the
straight cables' (max and p99 at most :data:`WELL_BELOW` of theirs), or where sag is negligible
(straight cables' max at most :data:`NEGLIGIBLE_ERROR`: every model agrees); ``coupled``
otherwise. A robot with a rigid platform is measured the same way at zero orientation (the
grid is of positions; the effector's position error decides the statics), and its report also
gives the orientation error of both models (rad, ``orientation_error``). It takes
milliseconds for a few hundred poses of a 4-cable robot (forward kinematics costs about 5 µs
per pose and cable, ``cdpr.costs``), so it runs in the request.
"""

from __future__ import annotations

import copy
import functools
import json
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from cdpr import cancel, grid
from cdpr.costs import estimate_fk_seconds, estimate_ik_seconds
from cdpr.positioning import positioning_error
from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics
from cdpr.types import FloatArray
from cdpr.workspace import grid_points

REPORT_VERSION = 1
SAMPLE_POSES = 400
TENSION_METHOD = "lp"
SMALL_ERROR = 2e-3  # m: the decoupled statics' largest error that counts as small
WELL_BELOW = 0.2  # the decoupled statics' max and p99 at most this fraction of straight's
NEGLIGIBLE_ERROR = 1e-4  # m: straight cables this good mean sag does not matter
BUDGET_SECONDS = 0.5  # the report's estimated cost at most (robots of many cables: fewer poses)
MIN_POSES = 27


def sample_box(robot: Robot) -> tuple[FloatArray, FloatArray, str]:
    """The robot's workspace box, or else the inner part of its anchors' footprint from just
    below the lowest anchor down by 60 % of the footprint's smaller side (not below z = 0)."""
    if robot.workspace_box is not None:
        low, high = robot.workspace_box
        return np.asarray(low), np.asarray(high), "workspace_box"
    anchors = robot.anchors
    low_xy, high_xy = anchors[:, :2].min(axis=0), anchors[:, :2].max(axis=0)
    extent = high_xy - low_xy
    side = float(max(np.min(extent), 1e-3))
    top = float(anchors[:, 2].min()) - 0.1 * side
    bottom = top - 0.6 * side
    if top > 0.0:  # not below the floor (z = 0) when the anchors are above it
        bottom = max(bottom, 0.05 * top)
    low = np.array([*(low_xy + 0.15 * extent), bottom])
    high = np.array([*(high_xy - 0.15 * extent), top])
    return low, high, "anchors"


def error_summary(errors: FloatArray) -> dict[str, Any]:
    """max, p99 and RMS (m) of the finite errors, and how many there are."""
    finite = errors[np.isfinite(errors)]
    if finite.size == 0:
        return {"max": None, "p99": None, "rms": None, "n": 0}
    return {
        "max": float(finite.max()),
        "p99": float(np.percentile(finite, 99)),
        "rms": float(np.sqrt(np.mean(finite**2))),
        "n": int(finite.size),
    }


def recommended_statics(straight: dict[str, Any], decoupled: dict[str, Any]) -> tuple[str, str]:
    """The default statics for these error summaries (m), and why."""
    if not straight["n"] or not decoupled["n"]:
        return "coupled", (
            "no pose of the sample was solved with an equilibrium for both models: coupled, "
            "the exact statics"
        )
    s_max, s_p99 = straight["max"], straight["p99"]
    d_max, d_p99 = decoupled["max"], decoupled["p99"]
    mm = 1e3
    if s_max <= NEGLIGIBLE_ERROR and d_max <= max(s_max, NEGLIGIBLE_ERROR):
        return "decoupled", (
            f"sag is negligible: straight cables err by {s_max * mm:.3g} mm at most, the "
            f"decoupled statics by {d_max * mm:.3g} mm"
        )
    if d_max <= SMALL_ERROR and d_max <= WELL_BELOW * s_max and d_p99 <= WELL_BELOW * s_p99:
        return "decoupled", (
            f"the decoupled statics errs by {d_max * mm:.3g} mm at most (p99 "
            f"{d_p99 * mm:.3g} mm), small and well below straight cables' "
            f"{s_max * mm:.3g} mm (p99 {s_p99 * mm:.3g} mm)"
        )
    return "coupled", (
        f"the decoupled statics errs by {d_max * mm:.3g} mm at most (p99 {d_p99 * mm:.3g} mm) "
        f"against straight cables' {s_max * mm:.3g} mm (p99 {s_p99 * mm:.3g} mm): not small "
        f"(at most {SMALL_ERROR * mm:g} mm) and well below them (at most {WELL_BELOW:g} of "
        "theirs), so the exact coupled statics is the default"
    )


def physics_report(robot: Robot, *, poses: int = SAMPLE_POSES) -> dict[str, Any]:
    """The report of ``robot`` (JSON-ready; lengths in m). A function of the configuration
    alone (the robot's name aside), so the reports of the last configurations seen are kept:
    registering the same robot again (a preset, a new name) costs nothing."""
    config = robot.to_dict()
    config.pop("name", None)
    return copy.deepcopy(_report(json.dumps(config, sort_keys=True), poses))


@functools.lru_cache(maxsize=256)
def _report(config: str, poses: int) -> dict[str, Any]:
    return compute_report(Robot.from_dict(json.loads(config)), poses=poses)


def affordable_poses(
    robot: Robot, *, cable_model: str, statics: str, models: int, seconds: float
) -> int:
    """How many poses an inverse kinematics (``statics``) and ``models`` forward kinematics
    solve within about ``seconds`` (``cdpr.costs``' estimates; at least
    :data:`MIN_POSES`): robots of more than 4 cables solve pose by pose."""
    m = robot.n_cables
    per_pose = (
        estimate_ik_seconds(1000, m, cable_model, statics)
        - estimate_ik_seconds(0, m, cable_model, statics)
    ) / 1000 + models * (estimate_fk_seconds(1000, m) - estimate_fk_seconds(0, m)) / 1000
    return max(MIN_POSES, int(seconds / per_pose))


def compute_report(robot: Robot, *, poses: int = SAMPLE_POSES) -> dict[str, Any]:
    """The report of ``robot``, computed (on fewer poses where they would take more than
    :data:`BUDGET_SECONDS`)."""
    started = time.perf_counter()
    low, high, source = sample_box(robot)
    poses = min(
        poses,
        affordable_poses(
            robot, cable_model="catenary", statics="decoupled", models=2, seconds=BUDGET_SECONDS
        ),
    )
    shape = grid.shape_for(high - low, poses)
    points = grid_points((low, high), shape)
    with np.errstate(all="ignore"):
        ik = inverse_kinematics(
            robot, points, cable_model="catenary", tension_method=TENSION_METHOD
        )
        feasible = ik.ok
        result = positioning_error(
            robot,
            points,
            ("straight", "decoupled"),
            tension_method=TENSION_METHOD,
            where=feasible,
        )
    # Both models on the same poses: where the decoupled statics' lengths have an equilibrium.
    both = np.isfinite(result.error["straight"]) & np.isfinite(result.error["decoupled"])
    straight = error_summary(np.where(both, result.error["straight"], np.nan))
    decoupled = error_summary(np.where(both, result.error["decoupled"], np.nan))
    sag = ik.sag_length[feasible]
    deflection = ik.max_deflection[feasible]
    statics, reason = recommended_statics(straight, decoupled)
    report: dict[str, Any] = {
        "version": REPORT_VERSION,
        "sample": {
            "box": {"min": low.tolist(), "max": high.tolist()},
            "box_source": source,
            "shape": list(shape),
            "poses": int(points.shape[0]),
            "feasible": int(feasible.sum()),
            "compared": int(both.sum()),
            "tension_method": TENSION_METHOD,
        },
        "sag": {
            "max": float(np.max(sag)) if sag.size else None,
            "p99": float(np.percentile(sag, 99)) if sag.size else None,
            "max_deflection": float(np.max(deflection)) if deflection.size else None,
        },
        "position_error": {
            "straight": straight,
            "decoupled": decoupled,
            "coupled": {"max": 0.0, "p99": 0.0, "rms": 0.0, "n": straight["n"]},
        },
        "recommended_statics": statics,
        "reason": reason,
    }
    if robot.platform is not None:  # rad, on the same poses as the position's
        report["orientation_error"] = {
            model: error_summary(np.where(both, result.orientation_error[model], np.nan))
            for model in ("straight", "decoupled")
        }
    report["seconds"] = round(time.perf_counter() - started, 4)
    return report


T = TypeVar("T")

# Registration computes the checks and the report in the request: each runs in a thread of its
# own under this deadline (cdpr.cancel: the core's checkpoints and HiGHS's time limits), and
# the request goes on without it if it has not finished by then (a solver call that never
# returns leaves its thread behind, at most MAX_ABANDONED of them: then none is started).
BOUNDED_SECONDS = 10.0
# How long past its deadline bounded() waits for the work to stop by itself.
GRACE_SECONDS = 0.25
MAX_ABANDONED = 2
_abandoned = 0
_abandoned_lock = threading.Lock()


class _Deadline:
    def __init__(self, seconds: float) -> None:
        self.deadline = time.monotonic() + seconds

    def __call__(self) -> str | None:
        return "deadline" if time.monotonic() >= self.deadline else None


def bounded(work: Callable[[], T], *, seconds: float = BOUNDED_SECONDS) -> tuple[bool, T | None]:
    """``(True, work())`` if it ends within about ``seconds``; ``(False, None)`` if it does
    not (or hit its deadline, or too many earlier ones never ended). An exception of ``work``
    is raised here."""
    global _abandoned
    with _abandoned_lock:
        if _abandoned >= MAX_ABANDONED:
            return False, None
    outcome: dict[str, Any] = {}
    done = threading.Event()

    def run() -> None:
        global _abandoned
        try:
            outcome["value"] = cancel.call_cancellable(_Deadline(seconds), work)
        except cancel.Cancelled:
            pass
        except BaseException as error:  # raised in the caller's thread
            outcome["error"] = error
        finally:
            with _abandoned_lock:
                if outcome.get("abandoned"):
                    _abandoned -= 1
                done.set()

    thread = threading.Thread(target=run, name="robot-registration-check", daemon=True)
    thread.start()
    if not done.wait(seconds + GRACE_SECONDS):
        with _abandoned_lock:
            if not done.is_set():
                outcome["abandoned"] = True
                _abandoned += 1
                return False, None
    if "error" in outcome:
        raise outcome["error"]
    if "value" not in outcome:
        return False, None
    return True, outcome["value"]
