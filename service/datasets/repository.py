"""Queries on datasets and their chunks; every query of the API side is scoped to one team."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import ColumnElement, and_, func, insert, select
from sqlalchemy.orm import Session

from service.db.tables import Dataset, DatasetChunk, Job, RobotRevision
from service.kit.pagination import PageParams, paginate


@dataclass(frozen=True)
class DatasetView:
    """A dataset row with what its resource shows of its robot revision and job."""

    dataset: Dataset
    robot_name: str
    robot_revision: int
    job_status: str | None
    job_error: str | None


def _view_query() -> Any:
    return (
        select(Dataset, RobotRevision.name, RobotRevision.revision, Job.status, Job.error)
        .join(RobotRevision, RobotRevision.id == Dataset.robot_id)
        .outerjoin(Job, Job.id == Dataset.job_id)
    )


def _view(row: Any) -> DatasetView:
    return DatasetView(
        dataset=row[0],
        robot_name=row[1],
        robot_revision=row[2],
        job_status=row[3],
        job_error=row[4],
    )


def view(session: Session, *, team_id: str, dataset_id: str) -> DatasetView | None:
    row = session.execute(
        _view_query().where(Dataset.id == dataset_id, Dataset.team_id == team_id)
    ).one_or_none()
    return None if row is None else _view(row)


def page(
    session: Session, *, team_id: str, robot_id: str | None, source: str | None, page: PageParams
) -> tuple[list[DatasetView], int]:
    """Newest first."""
    condition: ColumnElement[bool] = Dataset.team_id == team_id
    if robot_id is not None:
        condition = and_(condition, Dataset.robot_id == robot_id)
    if source is not None:
        condition = and_(condition, Dataset.source == source)
    rows, total = paginate(
        session,
        _view_query().where(condition).order_by(Dataset.created_at.desc(), Dataset.id),
        page,
    )
    return [_view(row) for row in rows], total


def by_id(session: Session, dataset_id: str) -> Dataset | None:
    return session.get(Dataset, dataset_id)


def add(session: Session, dataset: Dataset) -> Dataset:
    session.add(dataset)
    session.flush()
    return dataset


def add_chunk(
    session: Session,
    *,
    dataset_id: str,
    split: str,
    start: int,
    n_rows: int,
    inputs: bytes,
    targets: bytes,
) -> None:
    # One statement per chunk: never all of a large dataset's bytes in one parameter list.
    session.execute(
        insert(DatasetChunk).values(
            dataset_id=dataset_id,
            split=split,
            start=start,
            n_rows=n_rows,
            inputs=inputs,
            targets=targets,
        )
    )


def chunk_starts(session: Session, *, dataset_id: str, split: str) -> Sequence[int]:
    return session.scalars(
        select(DatasetChunk.start)
        .where(DatasetChunk.dataset_id == dataset_id, DatasetChunk.split == split)
        .order_by(DatasetChunk.start)
    ).all()


def chunk(session: Session, *, dataset_id: str, split: str, start: int) -> tuple[int, bytes, bytes]:
    """(n_rows, inputs, targets) of one chunk."""
    row = session.execute(
        select(DatasetChunk.n_rows, DatasetChunk.inputs, DatasetChunk.targets).where(
            DatasetChunk.dataset_id == dataset_id,
            DatasetChunk.split == split,
            DatasetChunk.start == start,
        )
    ).one()
    return int(row[0]), bytes(row[1]), bytes(row[2])


def chunks(session: Session, *, dataset_id: str, split: str) -> Iterator[tuple[int, bytes, bytes]]:
    """The chunks of one split in order, fetched one at a time (bounded memory)."""
    for start in chunk_starts(session, dataset_id=dataset_id, split=split):
        yield chunk(session, dataset_id=dataset_id, split=split, start=start)


def count_chunks(session: Session, *, dataset_id: str) -> int:
    return int(
        session.scalar(
            select(func.count())
            .select_from(DatasetChunk)
            .where(DatasetChunk.dataset_id == dataset_id)
        )
        or 0
    )
