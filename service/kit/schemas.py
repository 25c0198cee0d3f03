"""Field types shared by the domains' schemas: finite, bounded SI numbers."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

# Bounds keep every number far from float overflow in the core; they are documented in api.md.
MAX_COORDINATE = 1e5  # m
MAX_FORCE = 1e9  # N

Coordinate = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_COORDINATE, le=MAX_COORDINATE)]
Force = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_FORCE, le=MAX_FORCE)]
Point = Annotated[list[Coordinate], Field(min_length=3, max_length=3,
                                          description="[x, y, z] in m, world frame, z up")]
ForceVector = Annotated[list[Force], Field(min_length=3, max_length=3, description="N")]


class StrictModel(BaseModel):
    """Request bodies: unknown fields are errors, so a typo never passes silently."""

    model_config = ConfigDict(extra="forbid")
