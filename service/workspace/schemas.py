"""Query of the workspace route: the grid and the methods."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field

from service.kit.schemas import CableModel, IKMethods

GridCount = Annotated[int, Field(ge=2, le=60)]


class WorkspaceGrid(BaseModel):
    format: Literal["json", "png"] = Field(default="json", description="json or a PNG plot")
    nx: GridCount = Field(default=25, description="Grid nodes along x, over the box")
    ny: GridCount = Field(default=25, description="Grid nodes along y, over the box")
    nz: GridCount = Field(default=12, description="Grid nodes along z, over the box")


class WorkspaceQuery(IKMethods, WorkspaceGrid):
    """An ``nx`` × ``ny`` × ``nz`` grid over the robot's ``workspace_box``, solved with the
    methods; unknown query parameters are ignored, as on every route."""

    # The one method default that differs from IKMethods': this route has always drawn the
    # straight-cable workspace (as `cdpr.workspace.is_feasible` and `plots.workspace` do).
    cable_model: CableModel = Field(default="straight", description=(
        "`straight` (the default here: the paper's workspace) or `catenary` (docs/physics.md)"))
