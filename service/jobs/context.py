"""What a job handler sees while it runs, and how it ends.

A handler is a service-layer function ``handler(ctx) -> commit``: it does the long computation,
calling :meth:`JobContext.progress` (or :meth:`JobContext.check`) now and then, and returns a
``commit(session) -> result`` callable. The runner calls ``commit`` inside the very transaction
that marks the job ``succeeded`` (and only if this worker still holds the job's lease), so a
handler's output (a dataset, a model version) is stored exactly when the job succeeds.

``JobContext.params`` is the stored JSON of the job's parameters; a handler reads it once,
into its kind's :class:`service.jobs.params.JobParams` (``Params.from_stored(ctx.params)``).

A handler reports a bad request it can only detect while running (an infeasible setting, a
dataset too small) by raising :class:`JobFailed` or ``ValueError``: the job fails with that
message and is not retried.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, Protocol

from sqlalchemy.orm import Session

from service.db.engine import Database
from service.kit.settings import Settings

Commit = Callable[[Session], dict[str, Any] | None]


class JobFailed(Exception):
    """The job cannot succeed; the message is shown to the client as the job's ``error``."""


class JobStopped(Exception):
    """Raised inside a handler when its job was cancelled or its lease was lost."""

    def __init__(self, reason: Literal["cancelled", "lost"]) -> None:
        super().__init__(reason)
        self.reason = reason


class JobContext(Protocol):
    job_id: str
    team_id: str
    kind: str
    params: dict[str, Any]
    attempt: int
    db: Database
    settings: Settings

    def progress(self, **fields: Any) -> None:
        """Record progress (replaces the previous progress); raises :class:`JobStopped`."""

    def check(self) -> None:
        """Raise :class:`JobStopped` if the job was cancelled or this worker lost it."""


Handler = Callable[[JobContext], Commit]
