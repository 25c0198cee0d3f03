"""HTTP routes of the jobs table: list, read, cancel."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path, Query
from sqlalchemy import func, select
from starlette.responses import Response

from service.db.models import JobArtifact
from service.deps import ReadPrincipal, SessionDep, WritePrincipal, WriteSessionDep
from service.errors import NotFound
from service.jobs import repository, service
from service.jobs.schemas import JOB_ID_PATTERN, JobKind, JobList, JobPublic, JobStatus
from service.responses import FastJSONResponse, problem_responses
from service.routing import FastJSONRoute

router = APIRouter(prefix="/api/v1/jobs", tags=["jobs"], route_class=FastJSONRoute)
JobId = Annotated[str, Path(pattern=JOB_ID_PATTERN, description="The job's id")]


@router.get("", response_model=JobList, responses=problem_responses(401, 403, 422))
def list_jobs(
    principal: ReadPrincipal,
    session: SessionDep,
    status: Annotated[JobStatus | None, Query(description="Only jobs in this status")] = None,
    kind: Annotated[JobKind | None, Query(description="Only jobs of this kind")] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> FastJSONResponse:
    """The team's jobs, newest first (without `params`: read one job for those)."""
    rows, total = repository.page(session, team_id=principal.team_id, status=status, kind=kind,
                                  limit=limit, offset=offset)
    return FastJSONResponse({"items": [service.to_public(row, params=False) for row in rows],
                             "total": total,
                             "limit": limit, "offset": offset})


@router.get("/{job_id}", response_model=JobPublic,
            responses=problem_responses(401, 403, 404, 422))
def get_job(job_id: JobId, principal: ReadPrincipal, session: SessionDep) -> FastJSONResponse:
    """Status, progress, error and result of one job."""
    return FastJSONResponse(service.to_public(service.get(session, principal, job_id)))


@router.post("/{job_id}/cancel", status_code=202, response_model=JobPublic,
             responses={**problem_responses(401, 403, 404, 422),
                        409: {"description": "The job already ended (problem+json)"}})
def cancel_job(job_id: JobId, principal: WritePrincipal,
               session: WriteSessionDep) -> FastJSONResponse:
    """A queued job is cancelled at once; a running one stops at its next check (training:
    the next epoch) and then reads `cancelled`."""
    job = service.cancel(session, principal, job_id)
    return FastJSONResponse(service.to_public(job), status_code=202)


@router.get("/{job_id}/artifacts", responses=problem_responses(401, 403, 404, 422))
def list_artifacts(job_id: JobId, principal: ReadPrincipal,
                   session: SessionDep) -> FastJSONResponse:
    """The files a succeeded job stored (e.g. a trajectory batch's `results.csv`)."""
    service.get(session, principal, job_id)
    rows: list[Any] = session.execute(
        select(JobArtifact.name, JobArtifact.media_type, func.length(JobArtifact.data))
        .where(JobArtifact.job_id == job_id).order_by(JobArtifact.name)).all()  # type: ignore[assignment]
    return FastJSONResponse({"items": [
        {"name": name, "media_type": media_type, "bytes": int(size or 0),
         "url": f"/api/v1/jobs/{job_id}/artifacts/{name}"} for name, media_type, size in rows]})


@router.get("/{job_id}/artifacts/{name}",
            responses={**problem_responses(401, 403, 404, 422),
                       200: {"content": {"text/csv": {}, "application/json": {}},
                             "description": "The artifact's bytes"}})
def get_artifact(job_id: JobId,
                 name: Annotated[str, Path(pattern=r"^[A-Za-z0-9._-]{1,64}$")],
                 principal: ReadPrincipal, session: SessionDep) -> Response:
    """One artifact, as stored."""
    job = service.get(session, principal, job_id)
    artifact = session.get(JobArtifact, (job_id, name))
    if artifact is None:
        raise NotFound(f"job {job_id!r} ({job.status}) has no artifact {name!r}")
    filename = f"{job.kind}-{job_id[:8]}-{name}"
    return Response(artifact.data, media_type=artifact.media_type,
                    headers={"Content-Disposition": f'attachment; filename="{filename}"'})
