"""The training job: fit an ANFIS on a dataset, then register the next version in the commit.

The version (and its number) is written by ``commit``, inside the transaction that marks the
job succeeded and only while this worker holds the job's lease: a worker killed mid-training
leaves nothing behind, and the re-run job registers exactly one version.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from cdpr.anfis import ANFIS, TrainingHistory
from cdpr.anfis.training import Callback
from cdpr.robot import Robot
from cdpr.surrogate import fit_surrogate
from service.datasets import repository as datasets_repository
from service.datasets import storage
from service.db.tables import RobotRevision
from service.jobs.context import Commit, JobContext, JobFailed
from service.kit.errors import ServiceError
from service.models import memory
from service.models.metrics import evaluate
from service.models.params import TrainingParams
from service.models.registry import (
    Lineage,
    NewVersion,
    dataset_physics,
    parameters_of,
    register_version,
)
from service.models.schemas import AnfisSettings
from service.models.training import fitted_settings


def _mean(values: np.ndarray) -> float:
    return float(np.mean(values))


@dataclass(frozen=True)
class Fitted:
    """A trained model (its ``predict`` gives the sag, whatever its target), the target it
    learned and the statics its physics projects onto (None for the ``sag`` target)."""

    model: ANFIS
    target: str
    statics: str | None

    @property
    def sag_model(self) -> ANFIS:
        return self.model


def resolve_target(target: str, physics: dict[str, Any] | None, robot: Robot | None) -> str:
    """``anfis.target`` made definite: ``auto`` is ``horizontal_force`` for catenary data (or
    measured data, whose cable model is unknown) of a known robot whose cables weigh
    something, ``sag`` otherwise (straight or weightless cables have no catenary to invert;
    a platform robot's data: the core fits 6-number poses on the ``sag`` target only)."""
    if target != "auto":
        return target
    if robot is not None and robot.platform is not None:
        return "sag"
    cable_model = (physics or {}).get("cable_model")
    catenary = robot is not None and bool(np.all(robot.weight_per_length > 0))
    return "horizontal_force" if catenary and cable_model != "straight" else "sag"


def fit_model(
    settings: AnfisSettings,
    X: np.ndarray,
    Y: np.ndarray,
    X_check: np.ndarray | None,
    Y_check: np.ndarray | None,
    *,
    robot: Robot | None = None,
    physics: dict[str, Any] | None = None,
    callback: Callback | None = None,
) -> Fitted:
    """The fit the training job runs: ``settings`` on the dataset's splits, for ``robot`` (the
    revision the data were made for) and the ``physics`` of the data (``statics``: onto which
    equilibrium the ``horizontal_force`` target projects; unknown, as for measurements, is
    ``coupled``, the exact statics)."""
    params = settings.model_dump(exclude={"target"})
    target = resolve_target(settings.target, physics, robot)
    if target == "horizontal_force" and robot is None:
        raise ValueError("`anfis.target` 'horizontal_force' needs the robot the data were made for")
    statics = str((physics or {}).get("statics") or "coupled")
    has_check = X_check is not None and len(X_check) > 0
    model = fit_surrogate(
        robot,
        X,
        Y,
        X_check if has_check else None,
        Y_check if has_check else None,
        target=target,
        statics=statics,
        callback=callback,
        **params,
    )
    return Fitted(model=model, target=target, statics=statics if target != "sag" else None)


def train(ctx: JobContext) -> Commit:
    params = TrainingParams.from_stored(ctx.params)
    settings = params.anfis
    epochs = settings.epochs
    ctx.progress(stage="loading", epoch=0, epochs=epochs, fraction=0.0)
    try:
        with ctx.db.read_session() as session:
            dataset = datasets_repository.by_id(session, params.dataset_id)
            if dataset is not None:
                # Checked at submission too; again with this worker's limit (a job queued
                # before the limit was lowered, or by an API process with another setting),
                # before the data are loaded.
                problem = memory.memory_problem(
                    fitted_settings(settings, dataset),
                    n_train=int(dataset.n_train),
                    n_check=int(dataset.n_check),
                    n_outputs=int(dataset.n_cables),
                    limit=ctx.settings.max_training_bytes,
                )
                if problem is not None:
                    raise JobFailed(problem)
            X, Y, X_check, Y_check = storage.load_arrays(session, params.dataset_id)
            physics = dataset_physics(session, params.dataset_id)
            # The robot revision the data were made for: its geometry turns a horizontal-force
            # target into sag.
            revision = None if dataset is None else session.get(RobotRevision, dataset.robot_id)
            robot = None if revision is None else Robot.from_dict(revision.config)
    except ServiceError as error:  # the dataset went away since the submission
        raise JobFailed(f"dataset {params.dataset_id!r}: {error.detail}") from None
    has_check = X_check is not None and len(X_check) > 0
    # The RMSEs of the progress are of what the rule base learns: m of sag, or ln H.
    target = resolve_target(settings.target, physics, robot)
    rmse_unit = "ln H" if target == "horizontal_force" else "m"

    def on_epoch(epoch: int, history: TrainingHistory) -> None:
        # ctx.progress raises JobStopped once the job is cancelled: training stops here.
        train_rmse = history.train_rmse[-1]
        check = history.check_rmse
        check_rmse = None if check is None else check[-1]
        ctx.progress(
            stage="training",
            epoch=epoch + 1,
            epochs=epochs,
            fraction=(epoch + 1) / epochs,
            train_rmse=train_rmse.tolist(),
            check_rmse=None if check_rmse is None else check_rmse.tolist(),
            train_rmse_mean=_mean(train_rmse),
            check_rmse_mean=None if check_rmse is None else _mean(check_rmse),
            rmse_unit=rmse_unit,
        )

    try:
        fitted = fit_model(
            settings, X, Y, X_check, Y_check, robot=robot, physics=physics, callback=on_epoch
        )
    except ValueError as error:  # data the target cannot take (e.g. a pose under an anchor)
        raise JobFailed(f"`anfis.target`: {error}") from None
    model = fitted.model
    splits = {"train": (X, Y)}
    if has_check:
        splits["check"] = (X_check, Y_check)
    metrics = evaluate(model, splits)
    history = model.history_.to_dict()
    parameters = parameters_of(model)
    # The hyper-parameters as given, and what the fit made of them.
    version_settings = {
        **settings.model_dump(),
        "target": fitted.target,
        "target_statics": fitted.statics,
        "epochs_run": model.history_.n_epochs,
        "n_train": len(X),
        "n_check": len(X_check) if has_check else 0,
    }

    def commit(session: Session) -> dict[str, Any]:
        try:
            row = register_version(
                session,
                team_id=ctx.team_id,
                version=NewVersion(
                    name=params.name,
                    robot_name=params.robot_name,
                    source="trained",
                    parameters=parameters,
                    settings=version_settings,
                    metrics=metrics,
                    lineage=Lineage(
                        robot_id=params.robot_id, dataset_id=params.dataset_id, job_id=ctx.job_id
                    ),
                    history=history,
                    physics=physics,
                    description=params.description,
                    tags=params.tags,
                ),
            )
        except ServiceError as error:  # the name was taken for another robot meanwhile
            raise JobFailed(error.detail) from None
        return {"name": params.name, "version": row.version, "model_version_id": row.id}

    return commit
