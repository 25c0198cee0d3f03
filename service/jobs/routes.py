"""HTTP routes of the jobs table: list, read, cancel."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query
from starlette.responses import StreamingResponse

from service.db.deps import DatabaseDep, SessionDep, WriteSessionDep
from service.jobs import repository, service
from service.jobs.schemas import (
    JOB_FULL_ID_PATTERN,
    JOB_ID_PATTERN,
    JobKind,
    JobList,
    JobPublic,
    JobStatus,
)
from service.keys.deps import AuthenticatedRoute, ReadPrincipal, WritePrincipal
from service.kit.errors import NotFound
from service.kit.pagination import Page
from service.kit.responses import FastJSONResponse, problem_responses

router = APIRouter(prefix="/api/v1/jobs", tags=["jobs"], route_class=AuthenticatedRoute)
JobId = Annotated[
    str,
    Path(
        pattern=JOB_ID_PATTERN,
        description=(
            "The job's id, or a unique prefix of it of at least 8 characters (as the "
            "dashboard shows)"
        ),
    ),
]


@router.get("", response_model=JobList, responses=problem_responses(401, 403, 422))
def list_jobs(
    principal: ReadPrincipal,
    session: SessionDep,
    page: Page,
    status: Annotated[JobStatus | None, Query(description="Only jobs in this status")] = None,
    kind: Annotated[JobKind | None, Query(description="Only jobs of this kind")] = None,
) -> FastJSONResponse:
    """The team's jobs, newest first (without `params`: read one job for those)."""
    rows, total = repository.page(
        session, team_id=principal.team_id, status=status, kind=kind, page=page
    )
    return FastJSONResponse(
        page.answer([service.to_public(row, params=False) for row in rows], total)
    )


@router.get("/{job_id}", response_model=JobPublic, responses=problem_responses(401, 403, 404, 422))
def get_job(job_id: JobId, principal: ReadPrincipal, session: SessionDep) -> FastJSONResponse:
    """Status, progress, error and result of one job."""
    return FastJSONResponse(service.to_public(service.get(session, principal, job_id)))


@router.post(
    "/{job_id}/cancel",
    status_code=202,
    response_model=JobPublic,
    responses={
        **problem_responses(401, 403, 404, 422),
        409: {"description": "The job already ended (problem+json)"},
    },
)
def cancel_job(
    job_id: JobId, principal: WritePrincipal, session: WriteSessionDep
) -> FastJSONResponse:
    """A queued job is cancelled at once; a running one stops at its next check (training:
    the next epoch) and then reads `cancelled`."""
    job = service.cancel(session, principal, job_id)
    return FastJSONResponse(service.to_public(job), status_code=202)


FullJobId = Annotated[
    str,
    Path(pattern=JOB_FULL_ID_PATTERN, description="The job's full id (UUID): no prefix here"),
]


@router.delete(
    "/{job_id}",
    responses={
        **problem_responses(401, 403, 404, 422),
        200: {"description": "Deleted: the artifacts and bytes freed"},
        409: {"description": "Not a trajectory batch (problem+json)"},
    },
)
def delete_job(
    job_id: FullJobId, principal: WritePrincipal, session: WriteSessionDep
) -> FastJSONResponse:
    """Delete a trajectory batch and its artifacts. A queued batch never runs; a running one
    stops at its next check and stores nothing. Datasets' and models' jobs are not deleted
    this way (409)."""
    count, size = service.delete(session, principal, job_id)
    return FastJSONResponse({"id": job_id, "artifacts_deleted": count, "bytes_freed": size})


@router.delete(
    "/{job_id}/artifacts",
    responses={
        **problem_responses(401, 403, 404, 422),
        200: {"description": "Deleted: the artifacts and bytes freed"},
        409: {"description": "The job has not ended (problem+json)"},
    },
)
def delete_artifacts(
    job_id: FullJobId, principal: WritePrincipal, session: WriteSessionDep
) -> FastJSONResponse:
    """Delete the artifacts of an ended job (the job stays; its `result.artifacts` is then
    empty), freeing their storage."""
    count, size = service.delete_artifacts(session, principal, job_id)
    return FastJSONResponse({"id": job_id, "artifacts_deleted": count, "bytes_freed": size})


@router.get("/{job_id}/artifacts", responses=problem_responses(401, 403, 404, 422))
def list_artifacts(
    job_id: JobId, principal: ReadPrincipal, session: SessionDep
) -> FastJSONResponse:
    """The files a succeeded job stored (e.g. a trajectory batch's `results.csv`)."""
    job = service.get(session, principal, job_id)
    return FastJSONResponse(
        {
            "items": [
                {
                    "name": name,
                    "media_type": media_type,
                    "bytes": size,
                    "url": f"/api/v1/jobs/{job.id}/artifacts/{name}",
                }
                for name, media_type, size in repository.artifacts(session, job.id)
            ]
        }
    )


@router.get(
    "/{job_id}/artifacts/{name}",
    responses={
        **problem_responses(401, 403, 404, 422),
        200: {
            "content": {"text/csv": {}, "application/json": {}},
            "description": "The artifact's bytes",
        },
    },
)
def get_artifact(
    job_id: JobId,
    name: Annotated[
        str,
        Path(
            pattern=r"^[A-Za-z0-9._-]{1,64}$",
            description=("The artifact's name, e.g. `results.csv`"),
        ),
    ],
    principal: ReadPrincipal,
    session: SessionDep,
    database: DatabaseDep,
) -> StreamingResponse:
    """One artifact, as stored, streamed a few MB at a time."""
    job = service.get(session, principal, job_id)
    found = repository.artifacts(session, job.id, name)
    if not found:
        raise NotFound(f"job {job.id!r} ({job.status}) has no artifact {name!r}")
    _name, media_type, size = found[0]
    filename = f"{job.kind}-{job.id[:8]}-{name}"
    return StreamingResponse(
        repository.artifact_bytes(database, job.id, name, size),
        media_type=media_type,
        headers={
            "Content-Disposition": f'attachment; filename="{filename}"',
            "Content-Length": str(size),
        },
    )
