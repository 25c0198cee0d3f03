"""The stored side of a trajectory batch: its artifacts written into ``job_artifacts`` from
the files the worker streamed them to, a chunk at a time."""

from __future__ import annotations

import io
from typing import IO

from sqlalchemy import func, insert, select, text
from sqlalchemy.orm import Session

from service.db.tables import JobArtifact, utc_now

# Artifacts are copied from their files into the database this many bytes at a time.
STORE_CHUNK = 4 << 20


def store_artifact(
    session: Session,
    *,
    job_id: str,
    name: str,
    media_type: str,
    file: IO[bytes],
    chunk: int = STORE_CHUNK,
) -> int:
    """Insert one artifact row whose ``data`` is the rest of ``file``, copied ``chunk`` bytes at
    a time, in the session's transaction; its size.

    SQLite: the row is inserted with a zero blob of the file's size, then written through
    SQLite's incremental blob I/O. PostgreSQL: the row goes through ``COPY … FROM STDIN``
    with ``data`` as hex text, written chunk by chunk. Another database: one insert of the
    whole bytes. The worker's memory holds a chunk, never the artifact.
    """
    start = file.tell()
    size = file.seek(0, io.SEEK_END) - start
    file.seek(start)
    connection = session.connection()
    dialect = connection.dialect.name
    created = utc_now()
    if dialect == "sqlite":
        session.execute(
            insert(JobArtifact).values(
                job_id=job_id,
                name=name,
                media_type=media_type,
                data=func.zeroblob(size),
                created_at=created,
            )
        )
        rowid: int = session.execute(
            select(text("rowid"))
            .select_from(JobArtifact)
            .where(JobArtifact.job_id == job_id, JobArtifact.name == name)
        ).scalar_one()
        raw = connection.connection.driver_connection
        assert raw is not None
        with raw.blobopen("job_artifacts", "data", rowid) as blob:
            while data := file.read(chunk):
                blob.write(data)
    elif dialect == "postgresql":
        raw = connection.connection.driver_connection
        assert raw is not None
        fields = [_copy_text(job_id), _copy_text(name), _copy_text(media_type)]
        with (
            raw.cursor() as cursor,
            cursor.copy(
                "COPY job_artifacts (job_id, name, media_type, created_at, data) FROM STDIN"
            ) as copy,
        ):
            copy.write("\t".join([*fields, created.isoformat()]).encode() + b"\t\\\\x")
            while data := file.read(chunk):
                copy.write(data.hex().encode("ascii"))
            copy.write(b"\n")
    else:  # pragma: no cover - the service runs on SQLite or PostgreSQL
        session.add(
            JobArtifact(
                job_id=job_id,
                name=name,
                media_type=media_type,
                data=file.read(),
                created_at=created,
            )
        )
        session.flush()
    return size


def _copy_text(value: str) -> str:
    """A value in COPY's text format (backslash, tab and line ends escaped)."""
    return (
        value.replace("\\", "\\\\").replace("\t", "\\t").replace("\n", "\\n").replace("\r", "\\r")
    )
