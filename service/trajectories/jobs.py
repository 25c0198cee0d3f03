"""The worker side of a trajectory batch: evaluate every path, store CSV and JSON."""

from __future__ import annotations

import io
from typing import IO, Any

from sqlalchemy import func, insert, select, text
from sqlalchemy.orm import Session

from cdpr.robot import Robot
from service.db.tables import JobArtifact, utc_now
from service.jobs.context import Commit, JobContext, JobFailed
from service.kit.errors import ServiceError
from service.kit.security import Principal
from service.models import surrogates
from service.robots import repository as robots_repository
from service.trajectories import batch
from service.trajectories.service import evaluate_path


def evaluate_batch(ctx: JobContext) -> Commit:
    request = batch.TrajectoryBatchRequest.model_validate(ctx.params["request"])
    robot_id = str(ctx.params["robot_id"])
    with ctx.db.read_session() as session:
        row = robots_repository.by_id(session, team_id=ctx.team_id, robot_id=robot_id)
        if row is None:
            raise JobFailed(f"robot revision {robot_id} no longer exists")
        robot = Robot.from_dict(row.config)
        surrogate = _surrogate(session, ctx, robot)
    paths = batch.build_paths(request, robot.n_cables)
    names = batch.names(request)
    total = sum(path.nodes.shape[0] for path in paths)
    done = 0
    summaries = []
    # Each path is written to the artifacts' files as soon as it is evaluated and then
    # dropped: memory holds one path's evaluation, not the batch's text (about 1 GB at the
    # node limit when both artifacts were built in memory; bench/trajectory.py --batch).
    writer = batch.ArtifactWriter(robot_id, request, robot.n_cables)
    try:
        for index, path in enumerate(paths):
            ctx.check()
            result = evaluate_path(robot, batch.single(request, index), path, surrogate)
            writer.add(index, names[index], result)
            summaries.append(
                {
                    "name": names[index],
                    "n_nodes": int(path.nodes.shape[0]),
                    "summary": result.summary,
                }
            )
            del result
            done += path.nodes.shape[0]
            ctx.progress(
                fraction=done / total,
                paths_done=index + 1,
                paths_total=len(paths),
                nodes_done=done,
                nodes_total=total,
            )
        files = writer.finish()
    except BaseException:
        writer.close()
        raise

    def commit(session: Session) -> dict[str, Any]:
        for name, file in files.items():
            file.seek(0)
            store_artifact(
                session, job_id=ctx.job_id, name=name, media_type=batch.ARTIFACTS[name], file=file
            )
        return {
            "robot_id": robot_id,
            "paths": len(paths),
            "nodes": total,
            "surrogate": ctx.params.get("surrogate"),
            "summaries": summaries,
            "artifacts": {name: f"/api/v1/jobs/{ctx.job_id}/artifacts/{name}" for name in files},
        }

    return commit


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


def _surrogate(session: Session, ctx: JobContext, robot: Robot) -> Any:
    """The version pinned at submission (an alias moved since does not change the batch)."""
    pinned = ctx.params.get("surrogate")
    if pinned is None:
        return None
    principal = Principal.system(ctx.team_id, scope="read")
    try:
        return surrogates.load(session, principal, f"{pinned['name']}/{pinned['version']}", robot)
    except ServiceError as error:
        raise JobFailed(error.detail) from None
