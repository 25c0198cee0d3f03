"""Request and response bodies of the inverse kinematics route."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from service.kit.schemas import CableModel, IKMethods, Point, Statics, StrictModel, TensionMethod
from service.models.schemas import SURROGATE_DESCRIPTION, SurrogateRef

Column = Literal["chord_length", "cable_length", "sag_length", "max_deflection",
                 "horizontal_tension", "vertical_force", "tension_anchor", "tension_effector",
                 "residual_force", "sag_predicted", "cable_length_predicted"]


class IKRequest(IKMethods, StrictModel):
    """Poses to solve and the method; see docs/physics.md for the methods."""

    poses: list[Point] = Field(
        min_length=1, description="n x 3 end-effector positions P, m (n up to the server's "
        "limit, 200,000 by default; beyond it the answer is 413)")
    surrogate: SurrogateRef | None = Field(default=None, description=SURROGATE_DESCRIPTION)
    fields: list[Column] | None = Field(
        default=None, min_length=1, max_length=11,
        description="Only these columns in the answer (`status` always); default: all. "
        "A 100,000-pose answer with every column is about 64 MB of JSON.")


PerCable = list[list[float | None]]


class IKResponse(BaseModel):
    """Column-oriented: every list is indexed by pose; per-cable lists are pose x cable.

    A pose that cannot be solved has its `status` and nulls in its row. Columns left out by
    the request's `fields` are absent.
    """

    robot_id: str
    n_poses: int
    cable_model: CableModel
    tension_method: TensionMethod
    statics: Statics
    status: list[Literal["ok", "infeasible", "invalid", "not_converged"]]
    chord_length: PerCable | None = None
    cable_length: PerCable | None = None
    sag_length: PerCable | None = None
    max_deflection: PerCable | None = None
    horizontal_tension: PerCable | None = None
    vertical_force: PerCable | None = None
    tension_anchor: PerCable | None = None
    tension_effector: PerCable | None = None
    residual_force: list[float | None] | None = None
    sag_predicted: PerCable | None = Field(
        default=None, description="With `surrogate`: its sag, m (null where the pose is not ok)")
    cable_length_predicted: PerCable | None = Field(
        default=None, description="With `surrogate`: exact chord plus predicted sag, m")
