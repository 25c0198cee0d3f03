"""Reading datasets: one or a page of them as the API shows them (status from the job that
makes them, the physics that made their targets), and the checks a training or an import
makes of the dataset it names."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from service.datasets import repository
from service.db.tables import Dataset, aware
from service.kit.errors import Conflict, NotFound
from service.kit.pagination import PageParams
from service.kit.security import Principal

PHYSICS_METHODS = ("cable_model", "tension_method", "statics", "sampling")


def physics_of(dataset: Dataset, robot_revision: int | None) -> dict[str, Any]:
    """What is known of the physics that made a dataset's targets: for a generated dataset its
    spec's ``cable_model``, ``tension_method``, ``statics`` and ``sampling``; for uploaded
    measurements these are null (unknown). Both name the robot revision (``robot_id``,
    ``robot_revision``)."""
    spec = dataset.spec or {}
    generated = dataset.source == "generated"
    return {
        **{key: (spec.get(key) if generated else None) for key in PHYSICS_METHODS},
        "robot_id": dataset.robot_id,
        "robot_revision": robot_revision,
    }


def status(view: repository.DatasetView) -> str:
    if view.dataset.ready_at is not None:
        return "ready"
    if view.job_status in ("queued", "running", "failed", "cancelled"):
        return view.job_status
    return "failed"  # its job is gone, or succeeded without data (neither should happen)


def to_public(view: repository.DatasetView) -> dict[str, Any]:
    row = view.dataset
    created, ready = aware(row.created_at), aware(row.ready_at)
    state = status(view)
    return {
        "id": row.id,
        "name": row.name,
        "robot_id": row.robot_id,
        "robot_name": view.robot_name,
        "robot_revision": view.robot_revision,
        "source": row.source,
        "spec": row.spec,
        "physics": physics_of(row, view.robot_revision),
        "n_cables": row.n_cables,
        "n_train": row.n_train,
        "n_check": row.n_check,
        "status": state,
        "error": view.job_error if state == "failed" else None,
        "job_id": row.job_id,
        "summary": row.summary,
        "checksum": row.checksum,
        "created_at": created.isoformat() if created else None,
        "ready_at": ready.isoformat() if ready else None,
    }


def get(session: Session, principal: Principal, dataset_id: str) -> repository.DatasetView:
    view = repository.view(session, team_id=principal.team_id, dataset_id=dataset_id.lower())
    if view is None:
        raise NotFound(f"no dataset {dataset_id!r} in team {principal.team_name!r}")
    return view


def get_ready(session: Session, team_id: str, dataset_id: str) -> Dataset:
    """The team's dataset if its data are complete; NotFound (also another team's), Conflict."""
    view = repository.view(session, team_id=team_id, dataset_id=dataset_id.lower())
    if view is None:
        raise NotFound(f"no dataset {dataset_id!r}")
    if view.dataset.ready_at is None:
        raise Conflict(f"dataset {dataset_id!r} is not ready: it is {status(view)}")
    return view.dataset


def get_for_training(session: Session, team_id: str, dataset_id: str) -> tuple[Dataset, str | None]:
    """The team's dataset and, while its data are still being made, the id of the job making
    them (a training waits for it); Conflict if that job failed or was cancelled."""
    view = repository.view(session, team_id=team_id, dataset_id=dataset_id.lower())
    if view is None:
        raise NotFound(f"no dataset {dataset_id!r}")
    if view.dataset.ready_at is not None:
        return view.dataset, None
    state = status(view)
    if state in ("queued", "running") and view.dataset.job_id is not None:
        return view.dataset, view.dataset.job_id
    reason = f": {view.job_error}" if view.job_error else ""
    raise Conflict(
        f"dataset {dataset_id!r} will never be ready: its job {view.dataset.job_id} {state}{reason}"
    )


def list_page(
    session: Session,
    principal: Principal,
    *,
    robot_id: str | None,
    source: str | None,
    page: PageParams,
) -> dict[str, Any]:
    views, total = repository.page(
        session, team_id=principal.team_id, robot_id=robot_id, source=source, page=page
    )
    return page.answer([to_public(view) for view in views], total)
