"""Typed dependencies of the plumbing: the settings the app was built with.

The app's state (``app.state``) is read here and in the ``deps`` module of the layer that owns
each object (``db.deps``, ``keys.deps``, ``robots.deps``, …), never in a route.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from service.kit.settings import Settings


# Cheap dependencies are `async def`: FastAPI runs plain `def` dependencies in the thread pool,
# and a thread hop costs more than these functions.
async def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


SettingsDep = Annotated[Settings, Depends(get_settings)]
