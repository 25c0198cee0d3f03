"""The parameters of the ``trajectory_batch`` job: the robot revision, the request (its
methods resolved at submission) and the surrogate version pinned then."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

from service.jobs.params import JobParams
from service.trajectories.schemas import TrajectoryBatchRequest


class PinnedSurrogate(BaseModel):
    """``reference`` as the request gave it, resolved to version ``version`` of ``name``."""

    model_config = ConfigDict(frozen=True)

    reference: str
    name: str
    version: int


class TrajectoryBatchParams(JobParams):
    """Evaluate every path of ``request`` for the robot revision ``robot_id``."""

    robot_id: str
    request: TrajectoryBatchRequest
    surrogate: PinnedSurrogate | None = None
