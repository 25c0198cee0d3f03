"""Field types shared by the domains' schemas: finite, bounded SI numbers, and the names of
the method choices of every solve (their defaults: service.robots.defaults.IKMethods)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

# Bounds keep every number far from float overflow in the core; they are documented in api.md.
MAX_COORDINATE = 1e5  # m
MAX_FORCE = 1e9  # N

# Strict: a JSON number only (an integer or a float), never a string such as "1.5" or a
# boolean, which lax validation would turn into 1.5 or 1.0.
Coordinate = Annotated[
    float, Field(strict=True, allow_inf_nan=False, ge=-MAX_COORDINATE, le=MAX_COORDINATE)
]
Force = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-MAX_FORCE, le=MAX_FORCE)]
Point = Annotated[
    list[Coordinate],
    Field(min_length=3, max_length=3, description="[x, y, z] in m, world frame, z up"),
]
ForceVector = Annotated[list[Force], Field(min_length=3, max_length=3, description="N")]

# Text that both backends store alike and that is safe in CSV, logs and terminals: no NUL
# (PostgreSQL stores it in neither text nor jsonb), no other
# control character, C0 or C1 (ESC and CSI start terminal escape sequences).
NO_CONTROL_PATTERN = r"^[^\x00-\x1f\x7f-\x9f]*$"
# Free text (descriptions): tab and line ends allowed, no other control character.
TEXT_NO_CONTROL_PATTERN = r"^[^\x00-\x08\x0b\x0c\x0e-\x1f\x7f]*$"
PlainName = Annotated[str, Field(pattern=NO_CONTROL_PATTERN)]


def has_control_character(value: str) -> bool:
    """Whether ``value`` holds a character :data:`NO_CONTROL_PATTERN` refuses."""
    return any(ord(c) < 0x20 or 0x7F <= ord(c) <= 0x9F for c in value)


def _whole_number(value: Any) -> Any:
    # Lax validation takes `true` for 1 and `"5"` for 5; a JSON number only.
    if isinstance(value, bool | str | bytes):
        raise ValueError("must be an integer (a JSON number), not a boolean or a string")
    return value


# A count or a seed in a request body: an integer (an integral float such as 2.0 too), never
# `true` or `"5"`.
WholeNumber = Annotated[int, BeforeValidator(_whole_number)]

# The fields every paginated list answers with (kit/pagination.py), described once.
ITEMS_DESCRIPTION = "This page of the list"
TOTAL_DESCRIPTION = "How many there are in all (every page)"
LIMIT_DESCRIPTION = "The page size asked for (`?limit=`)"
OFFSET_DESCRIPTION = "How many were skipped before this page (`?offset=`)"


class StrictModel(BaseModel):
    """Request bodies: unknown fields are errors, so a typo never passes silently."""

    model_config = ConfigDict(extra="forbid")


# The choices of cdpr.options (CABLE_MODELS, TENSION_METHODS, STATICS), spelled out for the
# OpenAPI schema: kit is the plumbing every layer builds on and imports no core (pyproject.toml's
# import-linter contracts), so tests/service/test_kinematics.py holds them equal to the core's.
# The defaults are read from the core by service.robots.defaults.IKMethods. docs/physics.md says
# what each is.
CableModel = Literal["straight", "catenary"]
TensionMethod = Literal["lp", "min_norm", "closed_form"]
Statics = Literal["decoupled", "coupled"]
