"""Model registry: training submissions, numbered versions, aliases, archive, comparison.

A model (a name) belongs to one team and one robot name; its versions are numbered 1, 2, … in
the transaction that inserts them (the model's row is locked meanwhile), so concurrent
registrations never share or skip a number. Versions are immutable but for their description,
tags and archive mark.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
from collections.abc import Sequence
from functools import cache
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from cdpr.anfis import ANFIS
from cdpr.anfis import metrics as measures
from service.datasets import service as datasets
from service.db.engine import Database
from service.db.tables import (
    Dataset,
    Job,
    ModelVersion,
    RegisteredModel,
    RobotRevision,
    iso,
    utc_now,
)
from service.jobs import service as jobs
from service.jobs.queue import Enqueue
from service.kit.errors import Conflict, InvalidInput, NotFound, problem_entry
from service.kit.pagination import PageParams
from service.kit.security import Principal
from service.kit.settings import Settings
from service.models import limits, memory, repository
from service.models.schemas import AnfisSettings, ModelCreate, VersionUpdate
from service.robots import service as robots

HISTOGRAM_BINS = 20
MEASURES = ("rmse", "mae", "max_abs_error", "r")


@cache
def code_version() -> str:
    """The installed cdpr-sag version (the code that trains and serves)."""
    try:
        return importlib.metadata.version("cdpr-sag")
    except importlib.metadata.PackageNotFoundError:  # a source tree that is not installed
        return "unknown"


def canonical_json(document: Any) -> bytes:
    """Sorted keys, no spaces, shortest round-trip floats: the same document, the same bytes."""
    return json.dumps(document, sort_keys=True, separators=(",", ":"), allow_nan=False).encode(
        "utf-8"
    )


def checksum(parameters: dict[str, Any]) -> str:
    return hashlib.sha256(canonical_json(parameters)).hexdigest()


def parameters_of(model: ANFIS) -> dict[str, Any]:
    """The stored parameters: ``to_dict()`` without the training history (kept apart)."""
    document = model.to_dict()
    document.pop("history", None)
    return document


# -- metrics ---------------------------------------------------------------------------------
def split_metrics(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, Any]:
    """Per cable: rmse, mae, max_abs_error, r (None where undefined) and an error histogram."""
    correlations: list[float | None] = []
    for cable in range(y_true.shape[1]):
        try:
            correlations.append(float(measures.pearson_r(y_true[:, cable], y_pred[:, cable])))
        except ValueError:  # a constant column
            correlations.append(None)
    counts, edges = measures.error_histogram(y_true, y_pred, bins=HISTOGRAM_BINS)
    return {
        "n": int(y_true.shape[0]),
        "rmse": np.atleast_1d(measures.rmse(y_true, y_pred)).tolist(),
        "mae": np.atleast_1d(measures.mae(y_true, y_pred)).tolist(),
        "max_abs_error": np.atleast_1d(measures.max_abs_error(y_true, y_pred)).tolist(),
        "r": correlations,
        "histogram": {"edges": edges.tolist(), "counts": counts.T.tolist()},
    }


def evaluate(model: ANFIS, splits: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, Any]:
    """Metrics of every non-empty split {name: (inputs (n, 3), targets (n, m))}."""
    out = {}
    for split, (inputs, targets) in splits.items():
        if inputs.shape[0] > 0:
            predicted = limits.predict(model, inputs).reshape(targets.shape)
            out[split] = split_metrics(targets, predicted)
    return out


# -- registration ----------------------------------------------------------------------------
def register_version(
    session: Session,
    *,
    team_id: str,
    name: str,
    robot_name: str,
    robot_id: str,
    source: str,
    parameters: dict[str, Any],
    settings: dict[str, Any],
    metrics: dict[str, Any],
    history: dict[str, Any] | None = None,
    dataset_id: str | None = None,
    job_id: str | None = None,
    description: str = "",
    tags: Sequence[str] = (),
    physics: dict[str, Any] | None = None,
) -> ModelVersion:
    """Insert the next version of ``name`` (creating the model) in the caller's transaction.

    The caller commits; until then the model's row is locked, so the number is never taken
    twice. Conflict if ``name`` is a model of another robot name.
    """
    model = repository.lock_or_create_model(
        session, team_id=team_id, name=name, robot_name=robot_name
    )
    if model.robot_name != robot_name:
        raise Conflict(
            f"model {name!r} belongs to robot {model.robot_name!r}, not "
            f"{robot_name!r}; use another name"
        )
    if job_id is not None and "position_error" not in metrics:
        scoring = repository.scoring_job_of(session, job_id)
        if scoring is not None:  # the job that will score it at the effector
            metrics = {**metrics, "position_error": {"status": "pending", "job_id": scoring}}
    return repository.add_version(
        session,
        model_id=model.id,
        version=repository.next_version_number(session, model.id),
        source=source,
        robot_id=robot_id,
        dataset_id=dataset_id,
        job_id=job_id,
        code_version=code_version(),
        settings=settings,
        parameters=parameters,
        checksum=checksum(parameters),
        metrics=metrics,
        history=history,
        physics=physics,
        description=description,
        tags=list(dict.fromkeys(tags)),
        created_at=utc_now(),
    )


def dataset_physics(session: Session, dataset_id: str | None) -> dict[str, Any] | None:
    """The physics a version fitted or measured on ``dataset_id`` records (None: no dataset,
    or it is gone)."""
    if dataset_id is None:
        return None
    dataset = session.get(Dataset, dataset_id)
    if dataset is None:
        return None
    revision = session.get(RobotRevision, dataset.robot_id)
    return datasets.physics_of(dataset, None if revision is None else revision.revision)


def check_model_robot(session: Session, principal: Principal, name: str, robot_name: str) -> None:
    model = repository.model_by_name(session, team_id=principal.team_id, name=name)
    if model is not None and model.robot_name != robot_name:
        raise Conflict(
            f"model {name!r} belongs to robot {model.robot_name!r}, not "
            f"{robot_name!r}; use another name"
        )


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


def training_memory(anfis: dict[str, Any], *, n_train: int, n_check: int, n_outputs: int) -> int:
    """Estimated peak bytes of the fit of ``anfis`` (``AnfisSettings`` as a dict)."""
    return memory.training_bytes(
        n_train=n_train,
        n_check=n_check,
        n_outputs=n_outputs,
        mfs_per_input=anfis["mfs_per_input"],
        mf_type=anfis["mf_type"],
        method=anfis["method"],
        init=anfis["init"],
    )


def memory_problem(
    anfis: dict[str, Any], *, n_train: int, n_check: int, n_outputs: int, limit: int
) -> str | None:
    """Why the fit of ``anfis`` on such a dataset is refused, or None if it fits ``limit``."""
    needed = training_memory(anfis, n_train=n_train, n_check=n_check, n_outputs=n_outputs)
    if needed <= limit:
        return None
    counts = memory.mfs_of(anfis["mfs_per_input"])
    rules = int(np.prod(counts))
    return (
        f"`anfis.mfs_per_input` = {anfis['mfs_per_input']} gives {rules} rules; fitting "
        f"them ({anfis['method']}, {anfis['mf_type']}) on {n_train:,} training + "
        f"{n_check:,} checking rows of {n_outputs} cables needs about "
        f"{memory.human(needed)} ({needed:,} bytes), more than the limit of "
        f"{memory.human(limit)} ({limit:,} bytes, CDPR_MAX_TRAINING_BYTES): use fewer "
        f"membership functions or a smaller dataset"
    )


def check_training_memory(settings: Settings, anfis: AnfisSettings, dataset: Dataset) -> None:
    """422 naming `anfis.mfs_per_input` if the fit would need more than the setting allows."""
    problem = memory_problem(
        anfis.model_dump(),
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
        check_training_memory(settings, body.anfis, dataset)
    params = {
        "name": body.name,
        "robot_id": robot.id,
        "robot_name": robot.name,
        "dataset_id": dataset.id,
        "anfis": body.anfis.model_dump(),
        "description": body.description,
        "tags": list(body.tags),
    }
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
        params={"training_job_id": job.id, "name": body.name},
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
    force: bool = False,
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
        params={"model_version_id": version_id, "name": name, "version": number, "force": force},
        prepare=prepare,
    )
    return {"job_id": job.id, "name": name, "version": number, "model_version_id": version_id}


# -- reading ---------------------------------------------------------------------------------
def get_model(
    session: Session, principal: Principal, name: str, *, lock: bool = False
) -> RegisteredModel:
    model = repository.model_by_name(session, team_id=principal.team_id, name=name, lock=lock)
    if model is None:
        raise NotFound(f"no model {name!r} in team {principal.team_name!r}")
    return model


def get_version(
    session: Session, principal: Principal, name: str, number: int, *, lock: bool = False
) -> tuple[RegisteredModel, ModelVersion]:
    model = get_model(session, principal, name, lock=lock)
    row = repository.version(session, model_id=model.id, number=number)
    if row is None:
        raise NotFound(f"model {name!r} has no version {number}")
    return model, row


def version_summary(
    model: RegisteredModel, row: ModelVersion, aliases: Sequence[str]
) -> dict[str, Any]:
    return {
        "name": model.name,
        "version": row.version,
        "id": row.id,
        "source": row.source,
        "created_at": iso(row.created_at),
        "archived": row.archived_at is not None,
        "archived_at": iso(row.archived_at),
        "description": row.description,
        "tags": list(row.tags or []),
        "aliases": list(aliases),
        "checksum": row.checksum,
        "n_cables": len(row.parameters.get("consequents", [])),
        "lineage": {
            "robot_id": row.robot_id,
            "dataset_id": row.dataset_id,
            "job_id": row.job_id,
            "code_version": row.code_version,
        },
        "physics": row.physics,
        "metrics": row.metrics or {},
        "gate": gate_of(row),
    }


def score_of(row: ModelVersion) -> dict[str, Any] | None:
    """The version's ``metrics.position_error`` (None: never scored; ``status`` ``pending``:
    its scoring job has not finished)."""
    value = (row.metrics or {}).get("position_error")
    return dict(value) if isinstance(value, dict) else None


def gate_of(row: ModelVersion) -> dict[str, Any] | None:
    """The gate of a scored version (None: not scored, or not yet)."""
    scored = score_of(row)
    if scored is None or scored.get("status") != "scored":
        return None
    return dict(scored["gate"])


def physics_key(physics: dict[str, Any] | None) -> str:
    """`cable_model/tension_method/statics` of a version's physics (`?` where unknown): the
    versions of one key predict the same quantity and may be ranked together."""
    known = physics or {}
    return "/".join(str(known.get(field) or "?") for field in PHYSICS_FIELDS)


PHYSICS_FIELDS = ("cable_model", "tension_method", "statics")


def version_public(session: Session, model: RegisteredModel, row: ModelVersion) -> dict[str, Any]:
    return {
        **version_summary(model, row, repository.aliases_of_version(session, row.id)),
        "parameters": row.parameters,
        "settings": row.settings,
        "history": row.history,
    }


def model_publics(session: Session, models: Sequence[RegisteredModel]) -> list[dict[str, Any]]:
    ids = [model.id for model in models]
    counts = repository.version_counts(session, ids)
    aliases: dict[str, dict[str, int]] = {model_id: {} for model_id in ids}
    for model_id, alias, number, _ in repository.aliases(session, ids):
        aliases[model_id][alias] = number
    forced = repository.forced_aliases(session, ids)
    out = []
    for model in models:
        n_versions, latest = counts.get(model.id, (0, None))
        out.append(
            {
                "name": model.name,
                "robot_name": model.robot_name,
                "description": model.description,
                "created_at": iso(model.created_at),
                "latest_version": latest,
                "n_versions": n_versions,
                "aliases": aliases[model.id],
                "forced_aliases": forced.get(model.id, {}),
            }
        )
    return out


def list_models(
    session: Session, principal: Principal, *, robot_name: str | None, page: PageParams
) -> dict[str, Any]:
    rows, total = repository.models_page(
        session, team_id=principal.team_id, robot_name=robot_name, page=page
    )
    return page.answer(model_publics(session, rows), total)


def list_versions(
    session: Session, principal: Principal, name: str, *, include_archived: bool, page: PageParams
) -> dict[str, Any]:
    model = get_model(session, principal, name)
    rows, total = repository.versions_page(
        session, model_id=model.id, include_archived=include_archived, page=page
    )
    by_version: dict[str, list[str]] = {}
    for _, alias, _, version_id in repository.aliases(session, [model.id]):
        by_version.setdefault(version_id, []).append(alias)
    return page.answer(
        [version_summary(model, row, by_version.get(row.id, [])) for row in rows], total
    )


# -- changing --------------------------------------------------------------------------------
def update_model(
    session: Session, principal: Principal, name: str, description: str
) -> dict[str, Any]:
    model = get_model(session, principal, name, lock=True)
    model.description = description
    session.commit()
    return model_publics(session, [model])[0]


def update_version(
    session: Session, principal: Principal, name: str, number: int, changes: VersionUpdate
) -> dict[str, Any]:
    model, row = get_version(session, principal, name, number, lock=True)
    if changes.description is not None:
        row.description = changes.description
    if changes.tags is not None:
        row.tags = list(dict.fromkeys(changes.tags))
    session.commit()
    return version_public(session, model, row)


def set_archived(
    session: Session, principal: Principal, name: str, number: int, archived: bool
) -> dict[str, Any]:
    """Archive (soft delete) or restore a version. A version an alias points at cannot be
    archived: move or delete the alias first, so that no alias ever stops resolving unseen."""
    model, row = get_version(session, principal, name, number, lock=True)
    if archived and row.archived_at is None:
        aliases = repository.aliases_of_version(session, row.id)
        if aliases:
            raise Conflict(
                f"version {number} of {name!r} is what alias(es) "
                f"{', '.join(aliases)} point at; move or delete them first"
            )
        row.archived_at = utc_now()
    elif not archived:
        row.archived_at = None
    session.commit()
    return version_public(session, model, row)


def alias_problems(
    name: str, alias: str, row: ModelVersion, before: ModelVersion | None
) -> list[dict[str, Any]]:
    """Why moving ``alias`` from ``before`` to ``row`` needs ``force``: the version is worse
    than straight cables at the effector (its gate), or the move changes the physics every
    client of the alias gets (cable model, tension method or statics)."""
    problems: list[dict[str, Any]] = []
    gate = gate_of(row)
    if gate is not None and gate.get("worse_than_straight"):
        problems.append(
            {
                "type": "worse_than_straight",
                "message": f"version {row.version} of {name!r} is worse than straight cables at "
                f"the end effector: {gate['message']}",
                "gate": gate,
            }
        )
    if before is not None and before.id != row.id:
        old, new = physics_key(before.physics), physics_key(row.physics)
        if old != new:
            problems.append(
                {
                    "type": "physics_change",
                    "message": f"moving {alias!r} from version {before.version} ({old}) to "
                    f"version {row.version} ({new}) changes the physics (cable model/tension "
                    f"method/statics) every client of {name}@{alias} is solved with",
                    "from": before.physics,
                    "to": row.physics,
                }
            )
    return problems


def put_alias(
    session: Session,
    principal: Principal,
    name: str,
    alias: str,
    number: int,
    *,
    force: bool = False,
) -> dict[str, Any]:
    """Point ``alias`` at version ``number`` (created, or moved in one UPDATE). A move the gate
    refuses (:func:`alias_problems`) is 409 naming `force`, unless ``force``: the move is then
    made and recorded with the alias (who, when, why)."""
    model, row = get_version(session, principal, name, number, lock=True)
    if row.archived_at is not None:
        raise Conflict(f"version {number} of {name!r} is archived; an alias cannot point at it")
    existing = repository.alias(session, model_id=model.id, name=alias)
    before = None
    if existing is not None:
        before = repository.version_by_id(session, existing.version_id)
    unchanged = before is not None and before.id == row.id
    # Put again where it points: nothing changes (nor its record of a forced move).
    problems = [] if unchanged else alias_problems(name, alias, row, before)
    if problems and not force:
        raise Conflict(
            " ".join(problem["message"] for problem in problems)
            + '. To move it anyway, send it again with "force": true (the move is recorded).',
            errors=[
                problem_entry(
                    ("body", "force"),
                    problem["message"],
                    error_type=problem["type"],
                    **{
                        key: value
                        for key, value in problem.items()
                        if key not in ("type", "message")
                    },
                )
                for problem in problems
            ],
        )
    forced = None
    if problems:
        forced = {
            "by": principal.key_id,
            "at": iso(utc_now()),
            "version": row.version,
            "reasons": [problem["type"] for problem in problems],
            "message": " ".join(problem["message"] for problem in problems),
        }
    if unchanged and existing is not None:
        forced = existing.forced
    repository.set_alias(session, model_id=model.id, name=alias, version_id=row.id, forced=forced)
    session.commit()
    scored = score_of(row)
    return {
        "name": model.name,
        "alias": alias,
        "version": row.version,
        "previous_version": before.version if before is not None else None,
        "gate": gate_of(row),
        "scored": scored is not None and scored.get("status") == "scored",
        "forced": forced,
    }


def delete_alias(session: Session, principal: Principal, name: str, alias: str) -> None:
    model = get_model(session, principal, name, lock=True)
    if not repository.delete_alias(session, model_id=model.id, name=alias):
        raise NotFound(f"model {name!r} has no alias {alias!r}")
    session.commit()


def compare(
    session: Session, principal: Principal, name: str, numbers: Sequence[int]
) -> dict[str, Any]:
    """The versions' metrics side by side (lists indexed like ``numbers``)."""
    wanted = list(dict.fromkeys(numbers))
    model = get_model(session, principal, name)
    rows = {
        row.version: row for row in repository.versions(session, model_id=model.id, numbers=wanted)
    }
    missing = [n for n in wanted if n not in rows]
    if missing:
        raise NotFound(f"model {name!r} has no version {', '.join(map(str, missing))}")
    ordered = [rows[n] for n in wanted]
    splits = sorted(
        {split for row in ordered for split in (row.metrics or {}) if split != "position_error"}
    )
    metrics: dict[str, dict[str, list[Any]]] = {}
    mean: dict[str, dict[str, list[float | None]]] = {}
    for split in splits:
        metrics[split], mean[split] = {}, {}
        for measure in MEASURES:
            columns = [(row.metrics or {}).get(split, {}).get(measure) for row in ordered]
            metrics[split][measure] = columns
            mean[split][measure] = [_mean(column) for column in columns]
    return {
        "name": model.name,
        "versions": wanted,
        "source": [row.source for row in ordered],
        "created_at": [iso(row.created_at) for row in ordered],
        "dataset_id": [row.dataset_id for row in ordered],
        "physics": [row.physics for row in ordered],
        "history": [_curves(row.history) for row in ordered],
        "settings": [row.settings for row in ordered],
        "metrics": metrics,
        "mean": mean,
        **ranking(ordered),
    }


RANK_MEASURES = ("p99", "max")


def ranking(ordered: Sequence[ModelVersion]) -> dict[str, list[Any]]:
    """The versions' positioning error side by side, ranked within each physics (only versions
    of the same `cable_model/tension_method/statics` compete): by the surrogate's p99 on the
    scored poses, then its max; `best` marks rank 1 of each physics (null rank: not scored)."""
    scores = [score_of(row) for row in ordered]
    keys = [physics_key(row.physics) for row in ordered]
    measured: list[tuple[float, float] | None] = []
    for scored in scores:
        surrogate = (
            (scored or {}).get("poses", {}).get("surrogate")
            if (scored or {}).get("status") == "scored"
            else None
        )
        if surrogate is None or any(surrogate.get(m) is None for m in RANK_MEASURES):
            measured.append(None)
        else:
            measured.append((float(surrogate["p99"]), float(surrogate["max"])))
    rank: list[int | None] = [None] * len(ordered)
    for key in dict.fromkeys(keys):
        members = sorted(
            (i for i, k in enumerate(keys) if k == key and measured[i] is not None),
            key=lambda i: measured[i],  # type: ignore[arg-type,return-value]
        )
        for place, index in enumerate(members, start=1):
            rank[index] = place
    return {
        "physics_key": keys,
        "position_error": scores,
        "gate": [gate_of(row) for row in ordered],
        "rank": rank,
        "best": [value == 1 for value in rank],
    }


def _curves(history: dict[str, Any] | None) -> dict[str, Any] | None:
    """The training curves of a version: per epoch the mean over cables of the training and
    checking RMSE, and per cable the epoch whose parameters were kept (1-based)."""
    if not history or not history.get("train_rmse"):
        return None
    train = np.asarray(history["train_rmse"], dtype=np.float64)
    check = history.get("check_rmse")
    best = history.get("best_epoch")
    return {
        "train_rmse_mean": train.reshape(len(train), -1).mean(axis=1).tolist(),
        "check_rmse_mean": None
        if check is None
        else np.asarray(check, dtype=np.float64).reshape(len(train), -1).mean(axis=1).tolist(),
        "best_epoch": None if best is None else (np.atleast_1d(best).astype(int) + 1).tolist(),
    }


def _mean(values: list[float | None] | None) -> float | None:
    if not values or any(v is None for v in values):
        return None
    return float(np.mean(np.asarray(values, dtype=np.float64)))
