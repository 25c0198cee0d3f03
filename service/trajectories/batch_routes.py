"""HTTP route of trajectory batches (a job; results are the job's artifacts)."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

from service.db.deps import DatabaseDep
from service.jobs.deps import EnqueueDep
from service.jobs.schemas import QUOTA_RESPONSES, JobSubmitted
from service.keys.deps import AuthenticatedRoute, WritePrincipal
from service.kit.deps import SettingsDep
from service.kit.responses import FastJSONResponse, problem_responses
from service.models.deps import SurrogateDep
from service.robots.deps import RobotDep
from service.trajectories import batch

router = APIRouter(prefix="/api/v1/robots", tags=["trajectories"], route_class=AuthenticatedRoute)


@router.post(
    "/{robot_id}/trajectories/batches",
    status_code=202,
    response_model=JobSubmitted,
    responses={**problem_responses(400, 401, 403, 404, 409, 413, 422), **QUOTA_RESPONSES},
)
async def submit_batch(
    body: batch.TrajectoryBatchRequest,
    principal: WritePrincipal,
    loaded: RobotDep,
    db: DatabaseDep,
    settings: SettingsDep,
    enqueue: EnqueueDep,
    surrogates: SurrogateDep,
) -> FastJSONResponse:
    """Evaluate many paths in the background. Every path is checked now (a bad one is a 422
    naming `paths.<index>`); the job's result has each path's summary, and its artifacts
    `results.csv` and `results.json` every node."""
    job = await run_in_threadpool(
        lambda: batch.submit(
            db, settings, enqueue, principal, loaded=loaded, request=body, surrogates=surrogates
        )
    )
    return FastJSONResponse({"job_id": job.id}, status_code=202)
