"""Typed dependencies of the plumbing: the settings the app was built with.

The app's objects (service.kit.state) are read here and in the ``deps`` module of the layer that
owns each object (``db.deps``, ``keys.deps``, ``robots.deps``, …), never in a route.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from service.kit.settings import Settings
from service.kit.state import StateKey

SETTINGS: StateKey[Settings] = StateKey("settings")


# Cheap dependencies are `async def`: FastAPI runs plain `def` dependencies in the thread pool,
# and a thread hop costs more than these functions.
async def get_settings(request: Request) -> Settings:
    return SETTINGS.of(request.app)


SettingsDep = Annotated[Settings, Depends(get_settings)]
