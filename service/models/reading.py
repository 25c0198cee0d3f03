"""Reading the model registry: a team's models and versions as the API shows them, and what a
version's stored score and gate say."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy.orm import Session

from service.db.tables import ModelVersion, RegisteredModel, iso
from service.kit.errors import NotFound
from service.kit.pagination import PageParams
from service.kit.security import Principal
from service.models import repository

PHYSICS_FIELDS = ("cable_model", "tension_method", "statics")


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
