"""The app's surrogate loader (registered models, rebuilt once per process) as a dependency."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from service.kit.state import StateKey
from service.models.surrogates import Surrogates

SURROGATES: StateKey[Surrogates] = StateKey("surrogates")


async def get_surrogates(request: Request) -> Surrogates:
    return SURROGATES.of(request.app)


SurrogateDep = Annotated[Surrogates, Depends(get_surrogates)]
