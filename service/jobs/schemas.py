"""Response bodies of the jobs API."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from service.kit.schemas import (
    ITEMS_DESCRIPTION,
    LIMIT_DESCRIPTION,
    OFFSET_DESCRIPTION,
    TOTAL_DESCRIPTION,
)

JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]
JobKind = Literal["dataset", "training", "trajectory_batch", "scoring"]
JOB_ID_LENGTH = 36
MIN_PREFIX = 8
# A full id, or a unique prefix of at least MIN_PREFIX characters (the dashboard shows 8).
JOB_ID_PATTERN = r"^[0-9a-fA-F-]{8,36}$"
JOB_FULL_ID_PATTERN = r"^[0-9a-fA-F-]{36}$"


class JobPublic(BaseModel):
    id: str = Field(
        description="The job's id (UUID); a unique prefix of 8 or more characters also addresses it"
    )
    kind: JobKind = Field(
        description="`dataset` (generation), `training`, `trajectory_batch` or `scoring` (a "
        "new version's positioning error)"
    )
    status: JobStatus = Field(
        description="`queued`, `running`, then `succeeded`, `failed` or `cancelled`"
    )
    progress: dict[str, Any] | None = Field(
        description="Kind-specific; training: `epoch`, `epochs`, `train_rmse`, `check_rmse`; "
        "all kinds: `fraction` in [0, 1]"
    )
    error: str | None = Field(description="Why it failed (null: it did not)")
    result: dict[str, Any] | None = Field(description="What the job made (ids), on success")
    params: dict[str, Any] | None = Field(
        description="What was asked (null in lists: `GET /jobs/{job_id}` has it)"
    )
    attempts: int = Field(description="Claims so far (a lost worker's job is claimed again)")
    max_attempts: int = Field(description="Claims allowed before the job fails as lost")
    cancel_requested: bool = Field(
        description="A cancel was asked for; a running job stops at "
        "its next check and then reads `cancelled`"
    )
    submitted_by: str | None = Field(description="Id of the API key that submitted it")
    depends_on: str | None = Field(
        default=None,
        description="The job this one waits for (a training waits for the "
        "dataset job it was given): it stays `queued` until that job succeeded, and fails, "
        "saying so, if that job fails or is cancelled",
    )
    created_at: str = Field(description="When it was submitted (ISO 8601, UTC)")
    started_at: str | None = Field(description="When a worker first claimed it (null: not yet)")
    heartbeat_at: str | None = Field(
        description="When its worker last said it is alive (null: never claimed)"
    )
    finished_at: str | None = Field(description="When it ended (null: not yet)")


class JobList(BaseModel):
    items: list[JobPublic] = Field(description=ITEMS_DESCRIPTION)
    total: int = Field(description=TOTAL_DESCRIPTION)
    limit: int = Field(description=LIMIT_DESCRIPTION)
    offset: int = Field(description=OFFSET_DESCRIPTION)


class JobSubmitted(BaseModel):
    job_id: str = Field(description="The job: poll `GET /api/v1/jobs/{job_id}`")


# The answer of a job submission beyond the team's quota on queued work (jobs/service.py).
QUOTA_RESPONSES: dict[int | str, dict[str, Any]] = {
    429: {
        "description": "The team's quota of queued jobs (or of their estimated compute) is "
        "used up: `errors[0].field` names it; Retry-After says when to try again (problem+json)",
        "content": {
            "application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}
        },
    }
}
