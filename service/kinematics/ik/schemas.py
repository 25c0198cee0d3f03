"""Request and response bodies of the inverse kinematics route."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from service.kinematics.poses import Pose
from service.kit.schemas import CableModel, Statics, StrictModel, TensionMethod
from service.models.schemas import (
    ALLOW_PHYSICS_MISMATCH_DESCRIPTION,
    SURROGATE_DESCRIPTION,
    SurrogateRef,
)
from service.robots.defaults import IKMethods

Column = Literal[
    "poses",
    "chord_length",
    "cable_length",
    "sag_length",
    "max_deflection",
    "horizontal_tension",
    "vertical_force",
    "tension_anchor",
    "tension_effector",
    "residual_force",
    "residual_moment",
    "tensions_within_limits",
    "sag_predicted",
    "cable_length_predicted",
    "elastic_stretch",
    "sag_curve",
    "out_of_domain",
]
Reason = Literal[
    "not_finite",
    "on_anchor",
    "singular",
    "outside_frame",
    "below_floor",
    "cable_below_floor",
    "outside_box",
    "tension_infeasible",
    "not_converged",
]
REASON_DESCRIPTION = (
    "Per pose: null where `ok`, else why not (docs/api.md, Reasons): `not_finite`, `on_anchor`, "
    "`singular` (status `invalid`); `outside_frame` (outside the anchors' x-y box or above the "
    "highest anchor), `below_floor` (under the floor, z = min(0, lowest anchor, box bottom)), "
    "`cable_below_floor` (solved, but a cable would dip below the floor: made `infeasible`), "
    "`outside_box` (outside the robot's workspace box), `tension_infeasible` (inside, but no "
    "tensions within the limits), `not_converged`; the first that applies, in this order"
)
HINTS_DESCRIPTION = (
    "Hints about the whole batch, e.g. most poses outside the frame (are they in mm?); empty "
    "when none"
)


class IKRequest(IKMethods, StrictModel):
    """Poses to solve and the method; see docs/physics.md for the methods."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"poses": [[0, 0, 1], [2.8, 0, 1]]},
                {
                    "poses": [[1, 1, 1]],
                    "tension_method": "min_norm",
                    "statics": "coupled",
                    "fields": ["cable_length", "sag_length", "tension_effector"],
                },
                {"poses": [[0, 0, 1], [1, 1, 1]], "surrogate": "paper-sag@production"},
            ]
        }
    )

    poses: list[Pose] = Field(
        min_length=1,
        description="n end-effector poses: n x 3 positions P, m; for a robot with a "
        "`platform` also n x 6 [x, y, z, roll, pitch, yaw], m and rad (3 numbers: zero "
        "orientation; 6 for a point-mass robot is 422 naming `poses[i]`). n up to the "
        "server's limit, 200,000 by default; beyond it the answer is 413",
    )
    surrogate: SurrogateRef | None = Field(default=None, description=SURROGATE_DESCRIPTION)
    allow_physics_mismatch: bool = Field(
        default=False, description=ALLOW_PHYSICS_MISMATCH_DESCRIPTION
    )
    surrogate_fallback: bool = Field(
        default=False,
        description="With `surrogate`: at the poses outside the box the model was trained on "
        "(`out_of_domain`), `sag_predicted` and `cable_length_predicted` are the exact "
        "solve's instead of the model's extrapolation",
    )
    fields: list[Column] | None = Field(
        default=None,
        min_length=1,
        max_length=17,
        description="Only these columns in the answer (`status`, `reason` and `hints` always); "
        "default: all (`poses` and `residual_moment` only for a platform robot). "
        "A 100,000-pose answer with every column is about 64 MB of JSON.",
    )


PerCable = list[list[float | None]]


class IKResponse(BaseModel):
    """Column-oriented: every list is indexed by pose; per-cable lists are pose x cable.

    A pose that cannot be solved has its `status` and nulls in its row. Columns left out by
    the request's `fields` are absent.
    """

    robot_id: str = Field(
        description="The robot revision solved (its id, whichever way the path named it)"
    )
    n_poses: int = Field(description="How many poses were solved: the length of every column")
    cable_model: CableModel = Field(
        description="The methods the poses were solved with (with "
        "a `surrogate` and left out of the request: its)"
    )
    tension_method: TensionMethod = Field(description="As `cable_model`")
    statics: Statics = Field(description="As `cable_model`")
    status: list[Literal["ok", "infeasible", "invalid", "not_converged"]] = Field(
        description="Per pose: `ok`; `infeasible` (no tensions within the limits: outside the "
        "wrench-feasible workspace); `invalid` (on an anchor, not finite, or a singular "
        "structure matrix); `not_converged`. A pose not `ok` has nulls in its row, and its "
        "`reason`"
    )
    reason: list[Reason | None] = Field(description=REASON_DESCRIPTION)
    hints: list[str] = Field(description=HINTS_DESCRIPTION)
    poses: list[list[float]] | None = Field(
        default=None,
        description="Platform robots (or asked for in `fields`): the poses solved, 6 numbers "
        "each [x, y, z, roll, pitch, yaw] (m, rad; a 3-number pose with zero orientation)",
    )
    chord_length: PerCable | None = Field(
        default=None,
        description="|A_i - P| (a platform: |A_i - B_i|, B_i its attachment point), the "
        "straight distance from anchor to effector, m",
    )
    cable_length: PerCable | None = Field(
        default=None, description="L0, the unstrained cable length the winch pays out, m"
    )
    sag_length: PerCable | None = Field(
        default=None,
        description="L0 minus the chord: the length sag adds (what the ANFIS "
        "surrogates predict), m. For an elastic cable it is `sag_curve - elastic_stretch` and "
        "can be negative (the stretch exceeds the sag)",
    )
    elastic_stretch: PerCable | None = Field(
        default=None,
        description="e, the cable's elastic elongation under its tension, m (>= 0; 0 for an "
        "inextensible cable): the hanging cable is L0 + e long",
    )
    sag_curve: PerCable | None = Field(
        default=None,
        description="How much longer the hanging cable is than its chord, L0 + e - chord, m "
        "(>= 0): the sag alone, without the stretch",
    )
    max_deflection: PerCable | None = Field(
        default=None,
        description="The largest perpendicular distance between the cable and its chord, m",
    )
    horizontal_tension: PerCable | None = Field(
        default=None,
        description="H, the horizontal component of the cable's tension "
        "(constant along the cable), N",
    )
    vertical_force: PerCable | None = Field(
        default=None, description="V, the vertical force with which the anchor holds the cable, N"
    )
    tension_anchor: PerCable | None = Field(
        default=None, description="Tension at the anchor (the top of the cable), N"
    )
    tension_effector: PerCable | None = Field(
        default=None,
        description="Tension at the end effector, N. Under `decoupled` statics "
        "the tension limits bound the straight model's tensions, not these: a pose can be `ok` "
        "with an effector tension under the lower limit (76.8 N under 80 N for `paper` at "
        "[1, 1, 1]: the catenary's tension at the effector is smaller by about the weight of "
        "the cable's span); `tensions_within_limits` says so "
        "per pose. `coupled` statics bound the catenary's tensions themselves",
    )
    residual_force: list[float | None] | None = Field(
        default=None,
        description="|sum of the cable forces on the effector + its load|, N "
        "(what decoupled statics neglect, about 30 N for `paper`)",
    )
    residual_moment: list[float | None] | None = Field(
        default=None,
        description="Platform robots (or asked for in `fields`: 0 for a point mass): |sum of "
        "the moments of the cable forces and of the load about the platform's origin|, N m "
        "(coupled statics: zero to rounding)",
    )
    tensions_within_limits: list[bool | None] | None = Field(
        default=None,
        description="Per pose: every cable's tension at the anchor and at the "
        "effector within the robot's `tension_limits` (null where the pose is not ok); can be "
        "false for an `ok` pose under `decoupled` statics",
    )
    sag_predicted: PerCable | None = Field(
        default=None,
        description="With `surrogate`: its sag, m (null where the pose is not "
        "ok); clipped at 0 for inextensible cables, whose sag is never negative",
    )
    cable_length_predicted: PerCable | None = Field(
        default=None, description="With `surrogate`: exact chord plus predicted sag, m"
    )
    out_of_domain: list[bool] | None = Field(
        default=None,
        description="With `surrogate`, per pose: outside the box of the model's training "
        "inputs (its prediction there is an extrapolation; with `surrogate_fallback` the "
        "predicted columns hold the exact solve's values there)",
    )
