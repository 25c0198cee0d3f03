"""Query of the workspace route: the grid and the methods."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field

from service.kit.schemas import MAX_COORDINATE, CableModel
from service.models.schemas import SurrogateRef
from service.robots.defaults import IKMethods

GridCount = Annotated[int, Field(ge=2, le=60)]
# An angle of an orientation, rad: finite and bounded (any turn is a few multiples of pi).
Angle = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_COORDINATE, le=MAX_COORDINATE)]


class WorkspaceGrid(BaseModel):
    format: Literal["json", "png"] = Field(default="json", description="json or a PNG plot")
    nx: GridCount = Field(default=25, description="Grid nodes along x, over the box")
    ny: GridCount = Field(default=25, description="Grid nodes along y, over the box")
    nz: GridCount = Field(default=12, description="Grid nodes along z, over the box")


class WorkspaceQuery(IKMethods, WorkspaceGrid):
    """An ``nx`` × ``ny`` × ``nz`` grid over the robot's ``workspace_box``, solved with the
    methods; unknown query parameters are ignored, as on every route."""

    # The one method default that differs from IKMethods' (and from the core's: `catenary`,
    # cdpr.options.IKOptions, which `cdpr.workspace.is_feasible` and `plots.workspace` use):
    # this route draws the straight-cable workspace of the seed's Fig. 3 unless asked for the
    # catenary's, as docs/api.md says.
    cable_model: CableModel = Field(
        default="straight",
        description=(
            "`straight` (the default here: the paper's workspace) or `catenary` (docs/physics.md)"
        ),
    )
    quantity: Literal["feasible", "position_error"] = Field(
        default="feasible",
        description="`feasible`: which points are wrench-feasible; "
        "`position_error`: the positioning error of `model` at each feasible point, m (where "
        "the end effector settles, exact sagging cables, when the winches pay out that "
        "model's lengths; feasible: the catenary's `statics` solves the point)",
    )
    model: Literal["straight", "decoupled", "surrogate", "coupled"] = Field(
        default="decoupled",
        description="With `quantity=position_error`: the cable model "
        "whose lengths are paid out (`surrogate` needs `surrogate`)",
    )
    surrogate: SurrogateRef | None = Field(
        default=None,
        description="With `model=surrogate`: the registered model (`name@alias` or `name/version`)",
    )
    orientation: list[Angle] | None = Field(
        default=None,
        description="A platform robot's (roll, pitch, yaw), rad, held at every grid point "
        "(the constant-orientation workspace; `orientation=0.1&orientation=0&orientation=0`); "
        "default zero. A point-mass robot has none: 422",
    )
    z: (
        Annotated[float, Field(allow_inf_nan=False, ge=-MAX_COORDINATE, le=MAX_COORDINATE)] | None
    ) = Field(
        default=None,
        description="With `quantity=position_error&format=png`: the height of "
        "the horizontal slice drawn (the grid layer nearest it), m; default: the middle layer",
    )
