"""Request and response bodies of the robot registry."""

from __future__ import annotations

import re
from datetime import datetime
from typing import Annotated

from fastapi import Path
from pydantic import AfterValidator, BaseModel, Field

from service.kit.schemas import MAX_FORCE, ForceVector, Point, StrictModel

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$"
# An id (UUID), a name, or name@revision: never anything a database could choke on (NUL, …).
REFERENCE_PATTERN = r"^[A-Za-z0-9._@-]{1,80}$"
# The {robot_id} path parameter of every route that addresses one robot.
RobotRef = Annotated[str, Path(
    min_length=1, max_length=80, pattern=REFERENCE_PATTERN,
    description="A revision's id, or a name (its latest revision), or `name@revision`.")]
_ID_SHAPED = re.compile(r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$", re.I)
RESERVED_NAMES = frozenset({"presets"})
MAX_ANCHORS = 64



def _not_id_shaped(name: str) -> str:
    # Names and ids share the `{robot_id}` path segment, so a name must not look like an id.
    if _ID_SHAPED.match(name) or name in RESERVED_NAMES:
        raise ValueError("a robot name must not be shaped like an id (UUID) nor be `presets`")
    return name


RobotName = Annotated[str, Field(
    pattern=NAME_PATTERN, min_length=1, max_length=64,
    description="Letters, digits, `.`, `_`, `-`; not shaped like an id (UUID); not `presets`.",
    examples=["paper"],
), AfterValidator(_not_id_shaped)]

class CableIn(StrictModel):
    linear_density: float = Field(ge=0, le=1e4, allow_inf_nan=False,
                                  description="rho, kg per m of unstrained cable")
    axial_stiffness: float | None = Field(default=None, gt=0, le=1e13, allow_inf_nan=False,
                                          description="EA in N; null = inextensible")
    diameter: float | None = Field(default=None, gt=0, le=10, allow_inf_nan=False,
                                   description="m, informational")


class WorkspaceBox(StrictModel):
    min: Point
    max: Point


class RobotCreate(StrictModel):
    """A robot configuration. Posting an existing name creates its next revision."""

    name: RobotName
    anchors: list[Point] = Field(min_length=3, max_length=MAX_ANCHORS,
                                 description="m x 3 cable exit points A_i, m")
    cable: CableIn
    cable_overrides: list[CableIn | None] | None = Field(
        default=None, max_length=MAX_ANCHORS,
        description="Optional per-cable properties (one entry per anchor; null = `cable`)")
    tension_limits: list[Annotated[float, Field(ge=0, le=MAX_FORCE, allow_inf_nan=False)]] = (
        Field(min_length=2, max_length=2, description="[tau_min, tau_max], N"))
    end_effector_mass: float = Field(ge=0, le=1e7, allow_inf_nan=False, description="kg")
    external_force: ForceVector = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    gravity: float = Field(default=9.80665, ge=0, le=1e3, allow_inf_nan=False,
                           description="m/s^2")
    workspace_box: WorkspaceBox | None = None


class CableOut(BaseModel):
    linear_density: float
    axial_stiffness: float | None
    diameter: float | None


class WorkspaceBoxOut(BaseModel):
    min: list[float]
    max: list[float]


class RobotPublic(BaseModel):
    """A stored revision: the configuration as the core normalised it, with id and revision."""

    id: str
    revision: int
    name: str
    created_at: datetime
    anchors: list[list[float]]
    cable: CableOut
    cable_overrides: list[CableOut | None] | None
    tension_limits: list[float]
    end_effector_mass: float
    external_force: list[float]
    gravity: float
    workspace_box: WorkspaceBoxOut | None


class RobotList(BaseModel):
    items: list[RobotPublic]
    total: int
    limit: int
    offset: int
