"""Submitting the registry's jobs: a training (its request checked against the robot, the
dataset and the fit's estimated memory) with the scoring job that follows it, and the scoring
of a registered version."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from cdpr.surrogate import ANGLE_MFS
from service.datasets import reading as datasets
from service.datasets.storage import input_names
from service.db.engine import Database
from service.db.tables import Dataset, Job, ModelVersion, RobotRevision
from service.jobs import service as jobs
from service.jobs.queue import Enqueue
from service.kit.errors import Conflict, InvalidInput, problem_entry
from service.kit.security import Principal
from service.kit.settings import Settings
from service.models import memory
from service.models.params import ScoringParams, TrainingParams
from service.models.reading import get_version, score_of
from service.models.registry import check_model_robot
from service.models.schemas import AnfisSettings, ModelCreate
from service.robots import service as robots


def ready_dataset(
    session: Session, principal: Principal, dataset_id: str, robot: RobotRevision
) -> Dataset:
    """The dataset, if it is ready and made for a revision of ``robot``'s name and cables."""
    dataset = datasets.get_ready(session, principal.team_id, dataset_id)
    check_dataset_robot(session, principal, dataset, robot)
    return dataset


def training_dataset(
    session: Session, principal: Principal, dataset_id: str, robot: RobotRevision
) -> tuple[Dataset, str | None]:
    """The dataset to train on, made for a revision of ``robot``'s name and cables, and the
    id of the job still making its data (None once it is ready): the training waits for it."""
    dataset, making = datasets.get_for_training(session, principal.team_id, dataset_id)
    check_dataset_robot(session, principal, dataset, robot)
    return dataset, making


def check_dataset_robot(
    session: Session, principal: Principal, dataset: Dataset, robot: RobotRevision
) -> None:
    """422 naming `dataset_id` unless ``dataset`` is of a revision of ``robot``'s name, with
    its number of cables."""
    dataset_id = dataset.id
    origin = robots.repository.by_id(session, team_id=principal.team_id, robot_id=dataset.robot_id)
    if origin is None or origin.name != robot.name:
        origin_name = origin.name if origin is not None else "?"
        raise InvalidInput.at(
            ("body", "dataset_id"),
            f"`dataset_id` {dataset_id!r} was made for robot {origin_name!r}, not {robot.name!r}",
        )
    n_cables = len(robot.config["anchors"])
    if int(dataset.n_cables) != n_cables:
        raise InvalidInput.at(
            ("body", "dataset_id"),
            f"`dataset_id` {dataset_id!r} has "
            f"{dataset.n_cables} cables; robot {robot.name!r} has {n_cables}",
        )


def check_pose_target(anfis: AnfisSettings, dataset: Dataset) -> None:
    """422 naming `anfis.target`: a platform robot's dataset (6-number poses) is fitted on the
    `sag` target only (`auto` picks it); its `mfs_per_input` is one count (x, y, z; each
    varied angle gets the core's ANGLE_MFS)."""
    if len(input_names(dataset)) != 6:
        return
    if anfis.target == "horizontal_force":
        raise InvalidInput.at(
            ("body", "anfis", "target"),
            "`anfis.target` 'horizontal_force' projects onto a point mass's statics: a "
            "platform robot's dataset is fitted on 'sag' (or 'auto')",
        )
    if not isinstance(anfis.mfs_per_input, int):
        raise InvalidInput.at(
            ("body", "anfis", "mfs_per_input"),
            "`anfis.mfs_per_input` of a platform robot's dataset is one count (per position "
            f"coordinate; each varied angle gets {ANGLE_MFS})",
        )


def fitted_settings(anfis: AnfisSettings, dataset: Dataset) -> AnfisSettings:
    """The settings as the fit sees them: a platform dataset's count per input spelled out
    (x, y, z, then ANGLE_MFS per angle its orientation box varies), for the memory estimate."""
    box = (dataset.spec or {}).get("orientation_box")
    if len(input_names(dataset)) != 6 or box is None or not isinstance(anfis.mfs_per_input, int):
        return anfis
    varied = sum(low < high for low, high in zip(box["min"], box["max"], strict=True))
    mfs = [anfis.mfs_per_input] * 3 + [ANGLE_MFS] * varied
    return anfis.model_copy(update={"mfs_per_input": mfs})


def check_training_memory(settings: Settings, anfis: AnfisSettings, dataset: Dataset) -> None:
    """422 naming `anfis.mfs_per_input` if the fit would need more than the setting allows."""
    problem = memory.memory_problem(
        fitted_settings(anfis, dataset),
        n_train=int(dataset.n_train),
        n_check=int(dataset.n_check),
        n_outputs=int(dataset.n_cables),
        limit=settings.max_training_bytes,
    )
    if problem is not None:
        raise InvalidInput.at(("body", "anfis", "mfs_per_input"), problem)


def submit_training(
    db: Database, settings: Settings, enqueue: Enqueue, principal: Principal, body: ModelCreate
) -> dict[str, Any]:
    """Check the request (its fit's estimated memory too), then store and enqueue the job. A
    dataset whose job is still queued or running is accepted: the training job waits for it
    (``depends_on``) and fails, saying so, if that job fails or is cancelled."""
    with db.read_session() as session:
        robot = robots.resolve(session, principal, body.robot_id)
        robots.require_active(robot.name, robot.archived_at)
        dataset, making = training_dataset(session, principal, body.dataset_id, robot)
        check_model_robot(session, principal, body.name, robot.name)
        check_pose_target(body.anfis, dataset)
        check_training_memory(settings, body.anfis, dataset)
    params = TrainingParams.build(
        robot_id=robot.id,
        robot_name=robot.name,
        dataset_id=dataset.id,
        **body.model_dump(include={"name", "anfis", "description", "tags"}),
    )
    job = jobs.submit(
        db, settings, enqueue, principal, kind="training", params=params, depends_on=making
    )
    # The version is scored at the effector (service.models.scoring) by a job of its own, run
    # once the training succeeded.
    scoring = jobs.submit(
        db,
        settings,
        enqueue,
        principal,
        kind="scoring",
        params=ScoringParams.build(training_job_id=job.id, name=body.name),
        depends_on=job.id,
    )
    return {
        "job_id": job.id,
        "name": body.name,
        "version": None,
        "waits_for": making,
        "scoring_job_id": scoring.id,
    }


def scoring_refusal(session: Session, name: str, row: ModelVersion, *, force: bool) -> str | None:
    """Why a new scoring job of ``row`` is refused (409), or None: a scoring job of it is
    still queued or running; or it is scored already and ``force`` is not set."""
    scored = score_of(row)
    if scored is None:
        return None
    if scored.get("status") == "pending":
        job = session.get(Job, scored["job_id"]) if scored.get("job_id") else None
        if job is not None and job.status in ("queued", "running"):
            return (
                f"version {row.version} of {name!r} is being scored by job {job.id} "
                f"({job.status}): wait for it (GET /api/v1/jobs/{job.id}) or cancel it"
            )
        return None  # its scoring job failed or was cancelled: scored anew
    if not force:
        return (
            f"version {row.version} of {name!r} is scored already; to score it again, send "
            f'the request again with "force": true'
        )
    return None


def submit_scoring(
    db: Database,
    settings: Settings,
    enqueue: Enqueue,
    principal: Principal,
    name: str,
    number: int,
    *,
    force: bool,
) -> dict[str, Any]:
    """Score version ``number`` of ``name`` at the effector (``metrics.position_error``) by a
    ``scoring`` job (service.models.scoring), e.g. a version registered before scores existed.
    409 (naming `force`) where :func:`scoring_refusal` says why. A version without a score is
    marked ``pending`` with the job; a scored one keeps its score (and gate) until the job
    replaces it."""

    def refuse(session: Session, row: ModelVersion) -> None:
        why = scoring_refusal(session, name, row, force=force)
        if why is not None:
            raise Conflict(
                why, errors=[problem_entry(("body", "force"), why, error_type="already_scored")]
            )

    with db.read_session() as session:
        _, row = get_version(session, principal, name, number)
        refuse(session, row)
        version_id = row.id

    def prepare(session: Session, job: Job) -> None:
        # Checked again with the model locked: two requests never submit two jobs.
        _, locked = get_version(session, principal, name, number, lock=True)
        refuse(session, locked)
        if (score_of(locked) or {}).get("status") != "scored":
            locked.metrics = {
                **(locked.metrics or {}),
                "position_error": {"status": "pending", "job_id": job.id},
            }

    job = jobs.submit(
        db,
        settings,
        enqueue,
        principal,
        kind="scoring",
        params=ScoringParams.build(
            model_version_id=version_id, name=name, version=number, force=force
        ),
        prepare=prepare,
    )
    return {"job_id": job.id, "name": name, "version": number, "model_version_id": version_id}
