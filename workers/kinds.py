"""The kinds of job and the service-layer function that runs each.

Only the worker needs the handlers (the API stores and enqueues jobs by kind name), so this
table lives here and imports them plainly.
"""

from __future__ import annotations

from service.datasets.jobs import generate
from service.jobs.context import Handler
from service.models.jobs import train
from service.models.scoring import score_job
from service.trajectories.jobs import evaluate_batch

HANDLERS: dict[str, Handler] = {
    "dataset": generate,
    "training": train,
    "trajectory_batch": evaluate_batch,
    "scoring": score_job,
}


def handler(kind: str) -> Handler:
    try:
        return HANDLERS[kind]
    except KeyError:
        raise ValueError(f"unknown job kind {kind!r}; known: {', '.join(HANDLERS)}") from None
