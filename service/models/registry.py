"""Model registry: registering numbered versions and changing what may change of them.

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
from dataclasses import dataclass, field
from functools import cache
from typing import Any

from sqlalchemy.orm import Session

from cdpr.anfis import ANFIS
from service.datasets import reading as datasets
from service.db.tables import Dataset, ModelVersion, RobotRevision, utc_now
from service.kit.errors import Conflict
from service.kit.security import Principal
from service.models import repository
from service.models.reading import get_model, get_version, model_publics, version_public
from service.models.schemas import VersionUpdate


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


@dataclass(frozen=True)
class Lineage:
    """Where a version came from: the robot revision, the dataset and the job (None: not
    from one)."""

    robot_id: str
    dataset_id: str | None = None
    job_id: str | None = None


@dataclass(frozen=True)
class NewVersion:
    """A version to register: the model's ``name`` and robot name, how it was made
    (``source``: trained or imported), its stored parameters, settings and metrics."""

    name: str
    robot_name: str
    source: str
    parameters: dict[str, Any]
    settings: dict[str, Any]
    metrics: dict[str, Any]
    lineage: Lineage
    history: dict[str, Any] | None = None
    physics: dict[str, Any] | None = None
    description: str = ""
    tags: Sequence[str] = field(default_factory=tuple)


def register_version(session: Session, *, team_id: str, version: NewVersion) -> ModelVersion:
    """Insert the next version of ``version.name`` (creating the model) in the caller's
    transaction.

    The caller commits; until then the model's row is locked, so the number is never taken
    twice. Conflict if the name is a model of another robot name.
    """
    name, robot_name = version.name, version.robot_name
    model = repository.lock_or_create_model(
        session, team_id=team_id, name=name, robot_name=robot_name
    )
    if model.robot_name != robot_name:
        raise Conflict(
            f"model {name!r} belongs to robot {model.robot_name!r}, not "
            f"{robot_name!r}; use another name"
        )
    metrics = version.metrics
    lineage = version.lineage
    if lineage.job_id is not None and "position_error" not in metrics:
        scoring = repository.scoring_job_of(session, lineage.job_id)
        if scoring is not None:  # the job that will score it at the effector
            metrics = {**metrics, "position_error": {"status": "pending", "job_id": scoring}}
    return repository.add_version(
        session,
        model_id=model.id,
        version=repository.next_version_number(session, model.id),
        source=version.source,
        robot_id=lineage.robot_id,
        dataset_id=lineage.dataset_id,
        job_id=lineage.job_id,
        code_version=code_version(),
        settings=version.settings,
        parameters=version.parameters,
        checksum=checksum(version.parameters),
        metrics=metrics,
        history=version.history,
        physics=version.physics,
        description=version.description,
        tags=list(dict.fromkeys(version.tags)),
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
    """Conflict if ``name`` is a model of another robot name than ``robot_name``."""
    model = repository.model_by_name(session, team_id=principal.team_id, name=name)
    if model is not None and model.robot_name != robot_name:
        raise Conflict(
            f"model {name!r} belongs to robot {model.robot_name!r}, not "
            f"{robot_name!r}; use another name"
        )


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
