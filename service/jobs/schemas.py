"""Response bodies of the jobs API."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]
JobKind = Literal["dataset", "training", "trajectory_batch"]
JOB_ID_LENGTH = 36
MIN_PREFIX = 8
# A full id, or a unique prefix of at least MIN_PREFIX characters (the dashboard shows 8).
JOB_ID_PATTERN = r"^[0-9a-fA-F-]{8,36}$"


class JobPublic(BaseModel):
    id: str
    kind: JobKind
    status: JobStatus
    progress: dict[str, Any] | None = Field(
        description="Kind-specific; training: `epoch`, `epochs`, `train_rmse`, `check_rmse`; "
                    "all kinds: `fraction` in [0, 1]")
    error: str | None
    result: dict[str, Any] | None = Field(description="What the job made (ids), on success")
    params: dict[str, Any] | None = Field(
        description="What was asked (null in lists: `GET /jobs/{job_id}` has it)")
    attempts: int = Field(description="Claims so far (a lost worker's job is claimed again)")
    max_attempts: int
    cancel_requested: bool
    submitted_by: str | None = Field(description="Id of the API key that submitted it")
    depends_on: str | None = Field(
        default=None, description="The job this one waits for (a training waits for the "
        "dataset job it was given): it stays `queued` until that job succeeded, and fails, "
        "saying so, if that job fails or is cancelled")
    created_at: str
    started_at: str | None
    heartbeat_at: str | None
    finished_at: str | None


class JobList(BaseModel):
    items: list[JobPublic]
    total: int
    limit: int
    offset: int


class JobSubmitted(BaseModel):
    job_id: str
