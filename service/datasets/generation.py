"""Submitting a dataset's generation: the request checked (its size, its box, a grid's
feasible nodes), then the pending dataset and its queued ``dataset`` job stored together."""

from __future__ import annotations

import secrets

import numpy as np
from sqlalchemy.orm import Session

from cdpr import grid
from cdpr.costs import estimate_ik_seconds
from cdpr.platform.orientations import resolve_orientation_box
from cdpr.robot import Robot
from cdpr.workspace import probe_grid, resolve_box
from service.datasets import repository
from service.datasets.params import DatasetParams
from service.datasets.schemas import MAX_VALUES, DatasetCreate
from service.db.engine import Database
from service.db.tables import Dataset, Job, new_id, utc_now
from service.jobs import service as jobs
from service.jobs.queue import Enqueue
from service.kit.errors import InvalidInput
from service.kit.security import Principal
from service.kit.settings import Settings
from service.robots.defaults import with_default_statics
from service.robots.service import LoadedRobot


def sampling_box(robot: Robot, body: DatasetCreate) -> tuple[list[float], list[float]]:
    """The box to sample: the request's override or the robot's, checked min < max (by the
    core's ``resolve_box``)."""
    override = body.workspace_box
    try:
        low, high = resolve_box(robot, None if override is None else (override.min, override.max))
    except ValueError:
        if override is not None:
            raise InvalidInput.at(
                ("body", "workspace_box", "min"),
                "`workspace_box.min` must be < `workspace_box.max` on every axis",
            ) from None
        raise InvalidInput.at(
            ("body", "workspace_box"),
            "`workspace_box` is required: the robot has none to sample from",
        ) from None
    return low.tolist(), high.tolist()


def orientation_box(robot: Robot, body: DatasetCreate) -> dict[str, list[float]] | None:
    """The request's orientation box, rad: 422 naming `orientation_box` for a point-mass
    robot, a min above its max, or (with `sampling` `grid`) an angle that varies."""
    if body.orientation_box is None:
        return None
    given = body.orientation_box
    try:
        low, high = resolve_orientation_box(robot, (given.min, given.max))  # type: ignore[misc]
    except ValueError as error:
        raise InvalidInput.at(("body", "orientation_box"), str(error)) from None
    if body.sampling == "grid" and np.any(low < high):
        raise InvalidInput.at(
            ("body", "orientation_box"),
            "`orientation_box` varies an angle: `sampling` `grid` holds one orientation "
            "(give equal bounds), use `uniform` or `sobol`",
        )
    return {"min": low.tolist(), "max": high.tolist()}


def check_grid(
    robot: Robot,
    body: DatasetCreate,
    low: np.ndarray,
    high: np.ndarray,
    total: int,
    orientation: list[float] | None = None,
) -> None:
    """422 naming `sampling` if even the largest grid allowed (``grid.cap(total)`` nodes) would
    hold fewer than ``total`` feasible nodes, judged on the core's probe grid
    (``cdpr.workspace.probe_grid``)."""
    probe = probe_grid(
        robot,
        total,
        box=(low, high),
        cable_model=body.cable_model,
        tension_method=body.tension_method,
        statics=body.statics,
        orientation=orientation,
    )
    if not probe.may_suffice:
        raise InvalidInput.at(
            ("body", "sampling"),
            f'`sampling` "grid": only {probe.feasible} of {probe.nodes} nodes of a probe grid '
            f"of the box are feasible for this robot and method, so a grid with {total} "
            f"feasible nodes would need more than its cap of {probe.cap} nodes "
            f"({grid.MAX_NODES_PER_POINT} per point asked for); use `uniform` or `sobol` "
            f"sampling, or a `workspace_box` where more poses are feasible",
        )


def default_name(body: DatasetCreate, seed: int) -> str:
    """``sobol-min_norm-3998+1001-seed1``: the sampling, the tension method (and a cable model
    or statics other than the defaults), the counts and the seed, so that a list of datasets
    says which physics each holds."""
    methods: list[str] = [body.tension_method]
    if body.cable_model != "catenary":
        methods.append(body.cable_model)
    if body.statics != "decoupled":
        methods.append(body.statics)
    return f"{body.sampling}-{'-'.join(methods)}-{body.n_train}+{body.n_check}-seed{seed}"


def submit_generation(
    db: Database,
    settings: Settings,
    enqueue: Enqueue,
    principal: Principal,
    *,
    loaded: LoadedRobot,
    body: DatasetCreate,
) -> tuple[str, str]:
    """Check the request, then store the pending dataset and its queued job in one
    transaction and enqueue the job: (job_id, dataset_id)."""
    robot = loaded.robot
    # `statics` left out: the robot revision's default (its physics report's); the spec, the
    # job's params and the dataset's `physics` say which.
    body = with_default_statics(body, loaded)
    total = body.n_train + body.n_check
    width = robot.pose_size + robot.n_cables
    if total * width > MAX_VALUES:
        raise InvalidInput.at(
            ("body", "n_train"),
            f"`n_train` + `n_check` = {total} points of "
            f"{robot.pose_size} inputs and {robot.n_cables} cables is {total * width} "
            f"values; the limit is {MAX_VALUES}",
        )
    low, high = sampling_box(robot, body)
    angles = orientation_box(robot, body)
    if body.sampling == "grid":
        held = None if angles is None else angles["min"]
        check_grid(robot, body, np.asarray(low), np.asarray(high), total, held)
    seed = body.seed if body.seed is not None else secrets.randbits(63)
    dataset_id = new_id()
    params = DatasetParams.build(
        dataset_id=dataset_id,
        n_train=body.n_train,
        n_check=body.n_check,
        sampling=body.sampling,
        seed=seed,
        workspace_box={"min": low, "max": high},
        cable_model=body.cable_model,
        tension_method=body.tension_method,
        statics=body.statics,
        orientation_box=angles,
        pose_size=robot.pose_size,
    )
    spec = params.spec()
    name = body.name or default_name(body, seed)

    def prepare(session: Session, job: Job) -> None:
        repository.add(
            session,
            Dataset(
                id=dataset_id,
                team_id=principal.team_id,
                robot_id=loaded.id,
                name=name,
                source="generated",
                spec=spec,
                n_cables=robot.n_cables,
                n_train=body.n_train,
                n_check=body.n_check,
                job_id=job.id,
                created_at=utc_now(),
            ),
        )

    job = jobs.submit(
        db,
        settings,
        enqueue,
        principal,
        kind="dataset",
        params=params,
        prepare=prepare,
        # The IK of the points kept (the candidates drawn are more): for the team's quota.
        estimated_seconds=estimate_ik_seconds(
            body.n_train + body.n_check, robot.n_cables, body.cable_model, body.statics
        ),
    )
    return job.id, dataset_id
