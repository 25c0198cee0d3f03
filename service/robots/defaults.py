"""The defaults of the method choices: the core's for every request (:class:`IKMethods`), and
the robot revision's default statics for a request that leaves ``statics`` out.

A revision's default (``LoadedRobot.statics``) is the one its physics report chose
(``service.robots.report``: ``decoupled`` only where its positioning error is small and well
below straight cables', else ``coupled``), or the client's at registration. Every route that
takes ``statics`` (ik, trajectories and their batches, datasets, the workspace) applies it with
:func:`with_default_statics`, and its answer states the statics it used.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, TypeVar, cast

from pydantic import BaseModel, Field

from cdpr.options import DEFAULT
from service.kit.schemas import CableModel, Statics, TensionMethod
from service.robots.service import LoadedRobot

STATICS_DEFAULT = "default: the robot revision's default statics (see its physics report)"
STATICS_DESCRIPTION = (
    f"`decoupled` (the paper's) or `coupled` (exact); {STATICS_DEFAULT}. In a request that "
    "names a `surrogate`, left out: the surrogate's"
)


def _core_statics() -> Statics:
    """The core's default statics (``cdpr.options.DEFAULT``), for requests built in code."""
    return cast(Statics, DEFAULT.statics)


class IKMethods(BaseModel):
    """The three method choices of a solve, with the core's defaults
    (``cdpr.options.DEFAULT``: one set for the IK, trajectory, dataset and workspace requests).

    A mixin of request bodies (``class IKRequest(IKMethods, StrictModel)``) and of query models;
    it forbids nothing itself, so that a query model built on it ignores unknown parameters as
    every route does.
    """

    cable_model: CableModel = Field(
        default=cast(CableModel, DEFAULT.cable_model),
        description=(
            "`catenary` (Irvine's sagging cable) or `straight` (docs/physics.md). In a request "
            "that names a `surrogate`, left out: the surrogate's"
        ),
    )
    tension_method: TensionMethod = Field(
        default=cast(TensionMethod, DEFAULT.tension_method),
        description=(
            "`lp`, `min_norm` or `closed_form` (docs/physics.md). In a request that names a "
            "`surrogate`, left out: the surrogate's"
        ),
    )
    # Left out, a route solves with the robot revision's default statics
    # (with_default_statics); a factory, so that the OpenAPI schema shows no fixed default.
    statics: Statics = Field(default_factory=_core_statics, description=STATICS_DESCRIPTION)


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
