"""The robot revision's default statics, for a request that leaves ``statics`` out.

A revision's default (``LoadedRobot.statics``) is the one its physics report chose
(``service.robots.report``: ``decoupled`` only where its positioning error is small and well
below straight cables', else ``coupled``), or the client's at registration. Every route that
takes ``statics`` (ik, trajectories and their batches, datasets, the workspace) applies it with
:func:`with_default_statics`, and its answer states the statics it used.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, TypeVar

from service.kit.schemas import IKMethods
from service.robots.service import LoadedRobot

Methods = TypeVar("Methods", bound=IKMethods)


def with_default_statics(
    request: Methods, loaded: LoadedRobot, *, surrogate_physics: Mapping[str, Any] | None = None
) -> Methods:
    """``request`` with ``statics`` = the revision's default where the client left it out
    (``model_fields_set``) and the surrogate's physics (``surrogate_physics``, applied first by
    ``with_surrogate_physics``) does not set it; else ``request`` as it is."""
    if "statics" in request.model_fields_set or (surrogate_physics or {}).get("statics"):
        return request
    if request.statics == loaded.statics:
        return request
    return request.model_copy(update={"statics": loaded.statics})
