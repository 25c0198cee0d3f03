"""Request and response bodies of the forward kinematics route."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from service.kinematics.poses import Pose
from service.kit.schemas import MAX_COORDINATE, StrictModel

FKColumn = Literal[
    "poses",
    "cable_length",
    "chord_length",
    "sag_length",
    "length_residual",
    "horizontal_tension",
    "vertical_force",
    "tension_anchor",
    "tension_effector",
    "residual_force",
    "residual_moment",
    "within_limits",
]
FKCableModel = Literal["catenary", "straight"]
FKStatus = Literal["ok", "not_converged", "invalid", "unreachable"]
FKReason = Literal["invalid_lengths", "lengths_cannot_reach", "not_converged", "below_floor"]

# An unstrained length: finite, positive, bounded like every coordinate (docs/api.md).
CableLength = Annotated[float, Field(allow_inf_nan=False, gt=0, le=MAX_COORDINATE)]

# The paper robot's lengths for P = (0, 0, 1) and (0, -0.5, 1) under coupled statics (what
# `ik` answers there, to the micrometre).
_EXAMPLE_LENGTHS: Any = [6.403287, 6.403287, 6.403287, 6.403287]
_EXAMPLE_LENGTHS_2: Any = [6.727041, 6.727041, 6.103397, 6.103397]


class FKRequest(StrictModel):
    """Cable lengths to settle; see docs/physics.md ("Forward kinematics")."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"cable_lengths": [_EXAMPLE_LENGTHS]},
                {
                    "cable_lengths": [_EXAMPLE_LENGTHS, _EXAMPLE_LENGTHS_2],
                    "initial_poses": [[0.0, 0.0, 1.0], [0.0, -0.5, 1.0]],
                    "cable_model": "catenary",
                    "fields": ["poses", "tension_effector", "residual_force"],
                },
            ]
        }
    )

    cable_lengths: list[
        Annotated[
            list[CableLength],
            Field(
                description="One set: the unstrained length L0 of every cable of the robot, in its "
                "order, m"
            ),
        ]
    ] = Field(
        min_length=1,
        description="n x m unstrained cable lengths L0 (what the winches paid "
        "out), m; each set must hold one length per cable of the robot and every length must "
        "be finite and positive (else 422 naming `cable_lengths[i]` or `cable_lengths[i][j]`). "
        "n up to the server's pose limit, as for `ik` (413 beyond it)",
    )
    initial_poses: list[Pose] | None = Field(
        default=None,
        min_length=1,
        description="Where each solve starts, one [x, y, z] (a platform robot: or [x, y, z, "
        "roll, pitch, yaw], m and rad) per "
        "set of `cable_lengths` (a warm start, e.g. the previous pose along a path), m; "
        "default: the straight-cable least-squares pose. The equilibrium found is the same "
        "from any start where it is unique (docs/physics.md)",
    )
    cable_model: FKCableModel = Field(
        default="catenary",
        description="`catenary`: the exact equilibrium of sagging cables "
        "(the coupled statics); `straight`: weightless straight cables (inextensible ones: "
        "the least-squares pose)",
    )
    fields: list[FKColumn] | None = Field(
        default=None,
        min_length=1,
        max_length=12,
        description="Only these columns in the answer (`status`, `reason` and `hints` always); "
        "default: all",
    )


PerCable = list[list[float | None]]


class FKResponse(BaseModel):
    """Column-oriented: every list is indexed by set of lengths; per-cable lists are set x
    cable. A set that does not settle has its `status` and nulls in its row. Columns left out
    by the request's `fields` are absent."""

    robot_id: str = Field(description="The robot revision the lengths were solved for")
    n_poses: int = Field(description="How many sets of lengths (rows)")
    cable_model: FKCableModel = Field(description="The cable model of the request")
    status: list[FKStatus] = Field(
        description="`ok`; `not_converged`; `invalid` (a length the core cannot use); "
        "`unreachable` (the inextensible cables cannot all reach one point)"
    )
    reason: list[FKReason | None] = Field(
        description="Per set: null where `ok` above the floor; else `invalid_lengths`, "
        "`lengths_cannot_reach` (status `unreachable`), `not_converged`, or `below_floor` (an "
        "`ok` set that settles under the floor, z = min(0, lowest anchor, box bottom): where "
        "the lengths put the effector were there no floor; lengths in mm do this)"
    )
    hints: list[str] = Field(
        description="Hints about the batch: lengths far longer than the frame (mm?), sets that "
        "cannot reach, most sets below the floor; empty when none"
    )
    poses: list[list[float | None]] | None = Field(
        default=None,
        description="Where the end effector settles, [x, y, z] per set, m; a platform robot's "
        "[x, y, z, roll, pitch, yaw], m and rad (R = Rz(yaw) Ry(pitch) Rx(roll), angles in "
        "(-pi, pi])",
    )
    cable_length: PerCable | None = Field(
        default=None, description="The lengths L0 that were given, m"
    )
    chord_length: PerCable | None = Field(
        default=None, description="|A_i - P| at the pose found, m"
    )
    sag_length: PerCable | None = Field(default=None, description="L0 - chord, m")
    length_residual: PerCable | None = Field(
        default=None,
        description="Chord minus the distance the cable spans, m: zero to "
        "rounding at an exact equilibrium; the least-squares misfit of inextensible straight "
        "cables",
    )
    horizontal_tension: PerCable | None = Field(
        default=None, description="H, the horizontal component of each cable's tension, N"
    )
    vertical_force: PerCable | None = Field(
        default=None, description="V, the vertical force at the anchor, N"
    )
    tension_anchor: PerCable | None = Field(
        default=None, description="Tension at the anchor (the top of the cable), N"
    )
    tension_effector: PerCable | None = Field(
        default=None,
        description="Tension at the end effector, N (straight cables: the "
        "least-norm tensions, which can be negative)",
    )
    residual_force: list[float | None] | None = Field(
        default=None, description="|sum of the cable forces on the effector + its load|, N"
    )
    residual_moment: list[float | None] | None = Field(
        default=None,
        description="Platform robots only: |sum of the moments of the cable forces and of the "
        "load about the platform's origin|, N m",
    )
    within_limits: list[bool | None] | None = Field(
        default=None,
        description="Per set: every cable's tension within the robot's "
        "`tension_limits` (reported, not enforced: the effector settles where its lengths put "
        "it); null where the set is not ok",
    )
