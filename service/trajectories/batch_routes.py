"""HTTP route of trajectory batches (a job; results are the job's artifacts)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool

from service.jobs import service as jobs
from service.jobs.schemas import JobSubmitted
from service.keys.deps import WritePrincipal
from service.kit.responses import FastJSONResponse, problem_responses
from service.kit.routing import FastJSONRoute
from service.robots import service as robots
from service.robots.schemas import RobotRef
from service.trajectories import batch

router = APIRouter(prefix="/api/v1/robots", tags=["trajectories"], route_class=FastJSONRoute)


@router.post("/{robot_id}/trajectories/batches", status_code=202, response_model=JobSubmitted,
             responses=problem_responses(400, 401, 403, 404, 413, 422))
async def submit_batch(robot_id: RobotRef, body: batch.TrajectoryBatchRequest,
                       principal: WritePrincipal, request: Request) -> FastJSONResponse:
    """Evaluate many paths in the background. Every path is checked now (a bad one is a 422
    naming `paths.<index>`); the job's result has each path's summary, and its artifacts
    `results.csv` and `results.json` every node."""
    state = request.app.state
    loaded = await robots.load_for_request(state.db, state.robot_cache, principal, robot_id)
    await run_in_threadpool(batch.build_paths, body, loaded.robot.n_cables)
    pinned = await run_in_threadpool(_pin_surrogate, state, principal, body, loaded)
    params: dict[str, Any] = {"robot_id": loaded.id, "request": body.model_dump(mode="json"),
                              "surrogate": pinned}
    job = await run_in_threadpool(
        lambda: jobs.submit(state.db, state.settings, state.enqueue, principal,
                            kind="trajectory_batch", params=params))
    return FastJSONResponse({"job_id": job.id}, status_code=202)


def _pin_surrogate(state: Any, principal: Any, body: batch.TrajectoryBatchRequest,
                   loaded: Any) -> dict[str, Any] | None:
    """``name@alias`` is resolved now to a version, so the batch is reproducible."""
    if body.surrogate is None:
        return None
    from service.models import surrogates

    with state.db.read_session() as session:
        found = surrogates.load(session, principal, body.surrogate, loaded.robot)
    return {"reference": body.surrogate, "name": found.name, "version": found.version}
