"""The kinds of job and the service-layer function that runs each (resolved lazily)."""

from __future__ import annotations

import importlib
from typing import cast

from service.jobs.context import Handler

HANDLERS: dict[str, str] = {
    "dataset": "service.datasets.jobs:generate",
    "training": "service.models.jobs:train",
    "trajectory_batch": "service.trajectories.jobs:evaluate_batch",
}
KINDS = tuple(HANDLERS)


def handler(kind: str) -> Handler:
    try:
        target = HANDLERS[kind]
    except KeyError:
        raise ValueError(f"unknown job kind {kind!r}; known: {', '.join(KINDS)}") from None
    module_name, _, attribute = target.partition(":")
    return cast(Handler, getattr(importlib.import_module(module_name), attribute))
