"""Request and response bodies of the robot registry."""

from __future__ import annotations

import re
from datetime import datetime
from typing import Annotated, Literal

from fastapi import Path
from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from service.kit.schemas import (
    ITEMS_DESCRIPTION,
    LIMIT_DESCRIPTION,
    MAX_COORDINATE,
    MAX_FORCE,
    OFFSET_DESCRIPTION,
    TOTAL_DESCRIPTION,
    ForceVector,
    Point,
    Statics,
    StrictModel,
    TensionMethod,
)

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$"
# An id (UUID), a name, or name@revision: never anything a database could choke on (NUL, …).
REFERENCE_PATTERN = r"^[A-Za-z0-9._@-]{1,80}$"
# The {robot_id} path parameter of every route that addresses one robot.
RobotRef = Annotated[
    str,
    Path(
        min_length=1,
        max_length=80,
        pattern=REFERENCE_PATTERN,
        description="A revision's id, or a name (its latest revision), or `name@revision`.",
    ),
]
_ID_SHAPED = re.compile(r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$", re.I)
RESERVED_NAMES = frozenset({"presets"})
MAX_ANCHORS = 64
FLOOR_DESCRIPTION = (
    "World z of the ground, m, below every anchor: a pose below it is `infeasible` "
    "(`below_floor`), and so is one whose cable would dip below it (`cable_below_floor`); "
    "null: min(0, the lowest anchor, the bottom of `workspace_box`)"
)


def _not_id_shaped(name: str) -> str:
    # Names and ids share the `{robot_id}` path segment, so a name must not look like an id.
    if _ID_SHAPED.match(name) or name in RESERVED_NAMES:
        raise ValueError("a robot name must not be shaped like an id (UUID) nor be `presets`")
    return name


RobotName = Annotated[
    str,
    Field(
        pattern=NAME_PATTERN,
        min_length=1,
        max_length=64,
        description="Letters, digits, `.`, `_`, `-`; not shaped like an id (UUID); not `presets`.",
        examples=["paper"],
    ),
    AfterValidator(_not_id_shaped),
]


class CableIn(StrictModel):
    linear_density: float = Field(
        ge=0, le=1e4, allow_inf_nan=False, description="rho, kg per m of unstrained cable"
    )
    axial_stiffness: float | None = Field(
        default=None, gt=0, le=1e13, allow_inf_nan=False, description="EA in N; null = inextensible"
    )
    diameter: float | None = Field(
        default=None, gt=0, le=10, allow_inf_nan=False, description="m, informational"
    )


class WorkspaceBox(StrictModel):
    """An axis-aligned box, m: every coordinate of `min` below the same one of `max`."""

    min: Point = Field(description="Lower corner [x, y, z], m")
    max: Point = Field(description="Upper corner [x, y, z], m")


class PlatformIn(StrictModel):
    """A rigid platform (6 DOF): its poses are [x, y, z, roll, pitch, yaw] (m, rad)."""

    attachments: list[Point] = Field(
        min_length=3,
        max_length=MAX_ANCHORS,
        description="m x 3 points b_i where cable i attaches, platform frame, m: one row per "
        "anchor, in the anchors' order (else 422 naming `platform.attachments`)",
    )
    center_of_mass: Point = Field(
        default_factory=lambda: [0.0, 0.0, 0.0],
        description="c, where the weight and `external_force` act, platform frame, m",
    )


class RobotCreate(StrictModel):
    """A robot configuration. Posting an existing name creates its next revision."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "name": "paper-copy",
                    "anchors": [[4, 4, 4], [-4, 4, 4], [-4, -4, 4], [4, -4, 4]],
                    "cable": {"linear_density": 0.24, "axial_stiffness": None, "diameter": 0.008},
                    "tension_limits": [80, 3000],
                    "end_effector_mass": 100,
                    "workspace_box": {"min": [-3.5, -3.5, 0.2], "max": [3.5, 3.5, 3.0]},
                }
            ]
        }
    )

    name: RobotName
    anchors: list[Point] = Field(
        min_length=3, max_length=MAX_ANCHORS, description="m x 3 cable exit points A_i, m"
    )
    cable: CableIn = Field(description="The cable of every anchor (unless `cable_overrides`)")
    cable_overrides: list[CableIn | None] | None = Field(
        default=None,
        max_length=MAX_ANCHORS,
        description="Optional per-cable properties (one entry per anchor; null = `cable`)",
    )
    tension_limits: list[Annotated[float, Field(ge=0, le=MAX_FORCE, allow_inf_nan=False)]] = Field(
        min_length=2, max_length=2, description="[tau_min, tau_max], N"
    )
    end_effector_mass: float = Field(
        ge=0, le=1e7, allow_inf_nan=False, description="Mass of the end effector and its load, kg"
    )
    external_force: ForceVector = Field(
        default_factory=lambda: [0.0, 0.0, 0.0],
        description="[Fx, Fy, Fz] applied to the end effector besides its weight, N",
    )
    gravity: float = Field(
        default=9.80665,
        ge=0,
        le=1e3,
        allow_inf_nan=False,
        description="Acceleration of gravity (along -z), m/s^2",
    )
    workspace_box: WorkspaceBox | None = Field(
        default=None,
        description="The box that datasets sample and the workspace grid "
        "covers, m; null: none (give one in the dataset request)",
    )
    platform: PlatformIn | None = Field(
        default=None,
        description="A rigid platform whose cables attach at different points (poses of 6 "
        "numbers: position and orientation, docs/api.md, Rigid platforms); null or left out: "
        "a point mass (poses of 3 numbers). `end_effector_mass` is the platform's mass",
    )
    floor: float | None = Field(
        default=None,
        ge=-MAX_COORDINATE,
        le=MAX_COORDINATE,
        allow_inf_nan=False,
        description=FLOOR_DESCRIPTION,
    )
    statics: Statics | None = Field(
        default=None,
        description="The statics an `ik` request that leaves it out is solved with; null: "
        "the one the revision's `physics_report` recommends (`decoupled` only where its "
        "positioning error is small and well below straight cables', else `coupled`)",
    )


class RobotReplace(RobotCreate):
    """The whole configuration of the robot the path names (`name` may be left out; given, it
    must be the path's)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "anchors": [[4, 4, 4], [-4, 4, 4], [-4, -4, 4], [4, -4, 4]],
                    "cable": {"linear_density": 0.24, "axial_stiffness": None, "diameter": 0.008},
                    "tension_limits": [80, 3000],
                    "end_effector_mass": 110,
                    "workspace_box": {"min": [-3.5, -3.5, 0.2], "max": [3.5, 3.5, 3.0]},
                }
            ]
        }
    )

    name: RobotName | None = Field(  # type: ignore[assignment]
        default=None, description="Leave out, or the path's name"
    )


class CableOut(BaseModel):
    linear_density: float = Field(description="rho, kg per m of unstrained cable")
    axial_stiffness: float | None = Field(description="EA in N; null = inextensible")
    diameter: float | None = Field(description="m, informational (null: not given)")


class WorkspaceBoxOut(BaseModel):
    min: list[float] = Field(description="Lower corner [x, y, z], m")
    max: list[float] = Field(description="Upper corner [x, y, z], m")


class PlatformOut(BaseModel):
    attachments: list[list[float]] = Field(description="m x 3 points b_i, platform frame, m")
    center_of_mass: list[float] = Field(description="c, platform frame, m")


class RobotWarning(BaseModel):
    field: str = Field(description="The field the warning is about, e.g. `tension_limits`")
    code: str = Field(description="Stable name of the check, e.g. `mostly_infeasible`")
    message: str = Field(description="What is unusual, with the numbers")


class ErrorSummary(BaseModel):
    max: float | None = Field(
        description="Largest positioning error, m (orientation: rad; null: no pose)"
    )
    p99: float | None = Field(description="99th percentile, m (orientation: rad)")
    rms: float | None = Field(description="Root mean square, m (orientation: rad)")
    n: int = Field(description="Poses measured")


class ReportSample(BaseModel):
    box: WorkspaceBoxOut = Field(description="The box sampled, m")
    box_source: Literal["workspace_box", "anchors"] = Field(
        description="`workspace_box`, or a box derived from the anchors (the robot has none)"
    )
    shape: list[int] = Field(description="Grid nodes per axis (x, y, z)")
    poses: int = Field(description="Grid nodes")
    feasible: int = Field(description="Nodes the decoupled statics solves (its workspace)")
    compared: int = Field(description="Nodes where every model's lengths have an equilibrium")
    tension_method: TensionMethod = Field(description="The tensions of the statics solved")


class SagSummary(BaseModel):
    max: float | None = Field(description="Largest sag length (L0 minus chord), m")
    p99: float | None = Field(description="Its 99th percentile over cables and poses, m")
    max_deflection: float | None = Field(description="Largest deflection from the chord, m")


class PhysicsReport(BaseModel):
    """What each cable model costs at the end effector over a grid of the workspace
    (`service.robots.report`, docs/api.md): the effector settles where the exact (coupled)
    statics puts it for the lengths a model pays out."""

    version: int = Field(description="The report's format")
    sample: ReportSample = Field(description="The poses measured")
    sag: SagSummary = Field(description="How much the cables sag there")
    position_error: dict[str, ErrorSummary] = Field(
        description="`straight`, `decoupled` and `coupled` (exact: 0), m"
    )
    orientation_error: dict[str, ErrorSummary] | None = Field(
        default=None,
        description="A platform robot's only: `straight` and `decoupled`, the angle between "
        "the orientation the lengths settle at and the pose's, rad (`max`, `p99`, `rms`)",
    )
    recommended_statics: Statics = Field(description="The default statics it recommends")
    reason: str = Field(description="Why, with the figures")
    seconds: float = Field(description="How long the report took")


class RobotPublic(BaseModel):
    """A stored revision: the configuration as the core normalised it, with id and revision."""

    id: str = Field(description="The revision's id (UUID): addresses exactly this revision")
    revision: int = Field(description="1 for the first configuration of `name`, then 2, 3, …")
    name: str = Field(description="The robot's name, shared by all its revisions")
    created_at: datetime = Field(description="When the revision was stored (UTC)")
    anchors: list[list[float]] = Field(description="m x 3 cable exit points A_i, m")
    cable: CableOut = Field(description="The cable of every anchor (unless `cable_overrides`)")
    cable_overrides: list[CableOut | None] | None = Field(
        description="Per-cable properties (null entries: `cable`); null: none"
    )
    tension_limits: list[float] = Field(description="[tau_min, tau_max], N")
    end_effector_mass: float = Field(description="Mass of the end effector and its load, kg")
    external_force: list[float] = Field(
        description="[Fx, Fy, Fz] applied to the end effector besides its weight, N"
    )
    gravity: float = Field(description="Acceleration of gravity (along -z), m/s^2")
    workspace_box: WorkspaceBoxOut | None = Field(
        description="The box that datasets sample and the workspace grid covers, m; null: none"
    )
    platform: PlatformOut | None = Field(
        default=None,
        description="The rigid platform (poses of 6 numbers); absent for a point mass (poses "
        "of 3 numbers)",
    )
    floor: float | None = Field(default=None, description=FLOOR_DESCRIPTION)
    archived_at: datetime | None = Field(
        default=None,
        description="When the robot was archived (`DELETE`), UTC; null: active. An archived "
        "robot takes no new ik, fk, datasets, trainings or paths (409)",
    )
    warnings: list[RobotWarning] | None = Field(
        default=None,
        description="Only in the answer of a registration, and only when there are some: what "
        "the physics checks found unusual (docs/physics.md, Plausibility checks); what cannot "
        "be is 422",
    )
    statics: Statics = Field(
        description="The statics an `ik` request that leaves it out is solved with"
    )
    statics_source: Literal["report", "client", "default"] = Field(
        description="`report` (its `physics_report` chose), `client` (the request set it) or "
        "`default` (`decoupled`: made before reports existed)"
    )
    physics_report: PhysicsReport | None = Field(
        description="What straight cables and the decoupled statics cost at the effector "
        "(null: made before reports existed, or it could not be computed: then `coupled`)"
    )


class RobotList(BaseModel):
    items: list[RobotPublic] = Field(description=ITEMS_DESCRIPTION)
    total: int = Field(description=TOTAL_DESCRIPTION)
    limit: int = Field(description=LIMIT_DESCRIPTION)
    offset: int = Field(description=OFFSET_DESCRIPTION)
