"""The app's surrogate loader (registered models, rebuilt once per process) as a dependency."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from service.models.surrogates import Surrogates


async def get_surrogates(request: Request) -> Surrogates:
    surrogates: Surrogates = request.app.state.surrogates
    return surrogates


SurrogateDep = Annotated[Surrogates, Depends(get_surrogates)]
