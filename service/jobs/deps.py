"""The app's queue as a typed dependency."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from service.jobs.queue import Enqueue
from service.kit.state import StateKey

ENQUEUE: StateKey[Enqueue] = StateKey("queue")


async def get_enqueue(request: Request) -> Enqueue:
    return ENQUEUE.of(request.app)


EnqueueDep = Annotated[Enqueue, Depends(get_enqueue)]
