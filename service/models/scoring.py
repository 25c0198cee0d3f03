"""A version's score at the end effector: its positioning error, and the gate.

The poses scored are the checking split of the version's dataset (at most
:data:`MAX_POSES`, drawn with a fixed seed), else its training split, else (an import without a
dataset) a fixed grid of the robot's workspace (:func:`service.robots.report.physics_report`'s),
and, where every node lies in the robot's workspace box, the seed's standard paths (the closed
curve, eq. 7, and the Table II path: ``cdpr.trajectory``). The exact model is the physics of the
version's dataset (``model_versions.physics``; unknown methods: the robot revision's defaults).

At each pose the exact inverse kinematics (that physics) decides the workspace and the chord;
three sets of lengths are paid out: ``straight`` (the chords), ``exact`` (the physics' L0) and
``surrogate`` (the chord plus the model's sag, clipped at zero for inextensible cables, as the
``ik`` route serves it). The effector settles where the coupled statics puts it for those
lengths (:func:`cdpr.forward.forward_kinematics`); the error is the distance to the pose.

The gate: a version whose ``surrogate`` max or p99 exceeds the straight cables' on the poses or
on a path is ``worse_than_straight``; an alias moved to it is refused (409) unless forced.

Trained versions are scored by a ``scoring`` job that waits for the training job
(:func:`score_job`); imports in the request (bounded by :data:`MAX_POSES`).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from cdpr import trajectory
from cdpr.anfis import ANFIS
from cdpr.forward import forward_kinematics
from cdpr.grid import grid_points, shape_for
from cdpr.platform.pose import robot_poses
from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics
from cdpr.surrogate import predict_sag
from cdpr.types import FloatArray
from service.datasets import repository as datasets_repository
from service.datasets import storage
from service.db.tables import ModelVersion, RegisteredModel, RobotRevision
from service.jobs.context import Commit, JobContext, JobFailed
from service.models import limits, repository
from service.models.params import ScoringParams
from service.robots.report import SAMPLE_POSES, affordable_poses, error_summary, sample_box

SCORE_VERSION = 1
MAX_POSES = 2000
SAMPLE_SEED = 0
MODELS = ("surrogate", "straight", "exact")
TABLE_II_STEP = 0.05


def physics_methods(physics: dict[str, Any] | None, default_statics: str) -> dict[str, str]:
    """cable_model, tension_method, statics of the exact model (the robot's defaults where the
    version's physics does not know them)."""
    known = physics or {}
    return {
        "cable_model": known.get("cable_model") or "catenary",
        "tension_method": known.get("tension_method") or "lp",
        "statics": known.get("statics") or default_statics,
    }


def effector_errors(
    robot: Robot, poses: FloatArray, model: Any, methods: dict[str, str]
) -> dict[str, FloatArray]:
    """Per model (``surrogate``, ``straight``, ``exact``): the positioning error (n,) m at
    ``poses`` (n, 3), or a platform robot's (n, 3 or 6): the distance of the position (the
    orientation's error is not scored); NaN where the exact solve rejects the pose or no
    equilibrium is found."""
    poses = robot_poses(robot, poses)
    with np.errstate(all="ignore"):
        ik = inverse_kinematics(
            robot,
            poses,
            cable_model=methods["cable_model"],
            tension_method=methods["tension_method"],
            statics=methods["statics"],
        )
        lengths = {
            "surrogate": predict_sag(model, ik, robot=robot).cable_length,
            "straight": ik.chord_length,
            "exact": ik.cable_length,
        }
        out: dict[str, FloatArray] = {}
        for name in MODELS:
            error = np.full(poses.shape[0], np.nan)
            paid = lengths[name]
            rows = np.flatnonzero(ik.ok & np.all(np.isfinite(paid), axis=1))
            if rows.size:
                fk = forward_kinematics(robot, paid[rows], initial_poses=poses[rows])
                offset = fk.poses[:, :3] - poses[rows, :3]
                error[rows] = np.where(fk.ok, np.sqrt(np.sum(offset * offset, axis=1)), np.nan)
            out[name] = error
    return out


def summary(errors: dict[str, FloatArray]) -> dict[str, Any]:
    """Per model max, p99, rms, n over the poses where every model has an error, and the share
    of those poses where the surrogate is worse than straight cables."""
    both = np.all([np.isfinite(errors[name]) for name in MODELS], axis=0)
    out: dict[str, Any] = {
        name: error_summary(np.where(both, errors[name], np.nan)) for name in MODELS
    }
    n = int(both.sum())
    worse = errors["surrogate"][both] > errors["straight"][both]
    out["worse_than_straight_fraction"] = float(worse.mean()) if n else None
    out["n_poses"] = int(errors["straight"].shape[0])
    return out


def standard_paths(robot: Robot) -> dict[str, FloatArray]:
    """The seed's closed curve and Table II path, where the robot's box holds every node."""
    if robot.workspace_box is None:
        return {}
    low, high = robot.workspace_box
    out = {}
    for name, path in (
        ("closed_curve", trajectory.ellipse()),
        ("table_ii", trajectory.table_ii(TABLE_II_STEP)),
    ):
        if np.all((path.nodes >= low) & (path.nodes <= high)):
            out[name] = path.nodes
    return out


def gate(score: dict[str, Any]) -> dict[str, Any]:
    """``worse_than_straight`` and why: the first of the poses, then each path, where the
    surrogate's max or p99 exceeds the straight cables'."""
    places = [("poses", score["poses"]), *score.get("paths", {}).items()]
    for where, measured in places:
        for measure in ("max", "p99"):
            mine, theirs = measured["surrogate"][measure], measured["straight"][measure]
            if mine is not None and theirs is not None and mine > theirs:
                return {
                    "worse_than_straight": True,
                    "by": measure,
                    "on": where,
                    "surrogate": mine,
                    "straight": theirs,
                    "message": (
                        f"its positioning error ({measure} {mine * 1e3:.3g} mm on {where}) is "
                        f"worse than straight cables' ({theirs * 1e3:.3g} mm)"
                    ),
                }
    first = score["poses"]
    return {
        "worse_than_straight": False,
        "by": None,
        "on": None,
        "surrogate": first["surrogate"]["max"],
        "straight": first["straight"]["max"],
        "message": "no worse than straight cables at the effector (max and p99, poses and paths)",
    }


def score(
    robot: Robot,
    model: Any,
    *,
    physics: dict[str, Any] | None,
    default_statics: str,
    poses: FloatArray | None,
    poses_source: str,
    budget_seconds: float = 60.0,
) -> dict[str, Any]:
    """``metrics.position_error`` of ``model`` on ``poses`` (None: the robot's grid) and the
    standard paths (JSON-ready; lengths in m), within about ``budget_seconds`` of estimated
    cost (fewer poses beyond; the paths only if they fit too, or the robot has 4 cables, whose
    solves are vectorised)."""
    started = time.perf_counter()
    methods = physics_methods(physics, default_statics)
    # Robots of many cables (coupled statics above all) solve pose by pose: as many poses as
    # the estimated cost allows within `budget_seconds`, drawn with a fixed seed.
    allowed = affordable_poses(
        robot,
        cable_model=methods["cable_model"],
        statics=methods["statics"],
        models=len(MODELS),
        seconds=budget_seconds,
    )
    if poses is None:
        low, high, _ = sample_box(robot)
        poses = grid_points((low, high), shape_for(high - low, min(SAMPLE_POSES, allowed)))
        poses_source = "workspace_grid"
    if poses.shape[0] > allowed:
        rows = np.random.default_rng(SAMPLE_SEED).choice(poses.shape[0], allowed, replace=False)
        poses = poses[np.sort(rows)]
    paths = standard_paths(robot)
    left = allowed - poses.shape[0]
    result: dict[str, Any] = {
        "status": "scored",
        "version": SCORE_VERSION,
        "exact": methods,
        "poses_source": poses_source,
        "poses": summary(effector_errors(robot, poses, model, methods)),
        "paths": {
            name: summary(effector_errors(robot, nodes, model, methods))
            for name, nodes in paths.items()
            if sum(len(n) for n in paths.values()) <= max(left, 0) or robot.n_cables <= 4
        },
    }
    result["gate"] = gate(result)
    result["seconds"] = round(time.perf_counter() - started, 4)
    return result


def dataset_poses(session: Session, dataset_id: str | None) -> tuple[FloatArray | None, str]:
    """The poses to score on: the dataset's check split (else its train split), at most
    :data:`MAX_POSES` drawn with a fixed seed; None without a dataset."""
    if dataset_id is None:
        return None, "workspace_grid"
    dataset = datasets_repository.by_id(session, dataset_id)
    if dataset is None or dataset.ready_at is None:
        return None, "workspace_grid"
    split = "check" if int(dataset.n_check or 0) > 0 else "train"
    inputs, _, _ = storage.sample_split(
        session, dataset_id, split, limit=MAX_POSES, seed=SAMPLE_SEED
    )
    if len(inputs) == 0:
        return None, "workspace_grid"
    return np.asarray(inputs, dtype=np.float64), f"{split}_split"


IMPORT_BUDGET_SECONDS = 5.0  # an import is scored in its request
JOB_BUDGET_SECONDS = 60.0  # a trained version, by its scoring job


def score_row(session: Session, row: ModelVersion, model: ANFIS) -> dict[str, Any]:
    """The score of a stored version (its robot revision, dataset and physics)."""
    revision = session.get(RobotRevision, row.robot_id)
    if revision is None:
        raise ValueError(f"the robot revision {row.robot_id} of the version is gone")
    robot = Robot.from_dict(revision.config)
    poses, source = dataset_poses(session, row.dataset_id)
    return score(
        robot,
        limits.Blocked(model),
        physics=row.physics,
        default_statics=revision.statics or "decoupled",
        poses=poses,
        poses_source=source,
        budget_seconds=JOB_BUDGET_SECONDS,
    )


def with_score(metrics: dict[str, Any] | None, scored: dict[str, Any]) -> dict[str, Any]:
    """A new metrics document (so that the JSON column is seen as changed)."""
    return {**(metrics or {}), "position_error": scored}


def score_job(ctx: JobContext) -> Commit:
    """The ``scoring`` job: score the version the training job ``params.training_job_id``
    registered (or the version ``params.model_version_id``: ``POST …/versions/{version}/score``),
    and store it in the version's ``metrics.position_error``."""
    params = ScoringParams.from_stored(ctx.params)
    ctx.progress(stage="scoring", fraction=0.0)
    with ctx.db.read_session() as session:
        row = _version_to_score(session, ctx.team_id, params)
        version_id = row.id
        try:
            model = limits.rebuild(row.parameters)
            scored = score_row(session, row, model)
        except (limits.UnusableModel, ValueError) as error:
            raise JobFailed(f"version {row.version} cannot be scored: {error}") from None
    ctx.progress(stage="scoring", fraction=1.0)

    def commit(session: Session) -> dict[str, Any]:
        stored = session.get(ModelVersion, version_id)
        if stored is None:
            raise JobFailed("the version was deleted before its score was stored")
        stored.metrics = with_score(stored.metrics, scored)
        return {
            "name": params.name,
            "model_version_id": version_id,
            "version": stored.version,
            "scored": True,
            "gate": scored["gate"],
        }

    return commit


def _version_to_score(session: Session, team_id: str, params: ScoringParams) -> ModelVersion:
    version_id = params.model_version_id
    if version_id is not None:
        row = session.get(ModelVersion, version_id)
        model = None if row is None else session.get(RegisteredModel, row.model_id)
        if row is None or model is None or model.team_id != team_id:
            raise JobFailed(f"the model version {version_id} no longer exists")
        return row
    training = params.training_job_id
    assert training is not None  # ScoringParams holds one of the two
    found = repository.version_of_job(session, training)
    if found is None:
        raise JobFailed(f"the training job {training} registered no version")
    return found
