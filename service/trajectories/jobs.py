"""The worker side of a trajectory batch: evaluate every path, store CSV and JSON."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from cdpr.robot import Robot
from service.db.tables import JobArtifact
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
    named = []
    for index, path in enumerate(paths):
        ctx.check()
        named.append((names[index], evaluate_path(robot, batch.single(request, index), path,
                                                  surrogate)))
        done += path.nodes.shape[0]
        ctx.progress(fraction=done / total, paths_done=index + 1, paths_total=len(paths),
                     nodes_done=done, nodes_total=total)
    artifacts = {"results.csv": batch.to_csv(named, robot.n_cables),
                 "results.json": batch.to_json(robot_id, request, named)}
    summaries = [{"name": name, "n_nodes": int(result.path.nodes.shape[0]),
                  "summary": result.summary} for name, result in named]

    def commit(session: Session) -> dict[str, Any]:
        for name, data in artifacts.items():
            session.add(JobArtifact(job_id=ctx.job_id, name=name,
                                    media_type=batch.ARTIFACTS[name], data=data))
        return {"robot_id": robot_id, "paths": len(paths), "nodes": total,
                "surrogate": ctx.params.get("surrogate"), "summaries": summaries,
                "artifacts": {name: f"/api/v1/jobs/{ctx.job_id}/artifacts/{name}"
                              for name in artifacts}}

    return commit


def _surrogate(session: Session, ctx: JobContext, robot: Robot) -> Any:
    """The version pinned at submission (an alias moved since does not change the batch)."""
    pinned = ctx.params.get("surrogate")
    if pinned is None:
        return None
    principal = Principal.system(ctx.team_id, scope="read")
    try:
        return surrogates.load(session, principal, f"{pinned['name']}/{pinned['version']}",
                               robot)
    except ServiceError as error:
        raise JobFailed(error.detail) from None
