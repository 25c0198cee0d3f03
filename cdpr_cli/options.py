"""Options several commands share, written once: the three method choices of a solve."""

from __future__ import annotations

from typing import Annotated

import typer

CableModelOption = Annotated[
    str | None,
    typer.Option(help="straight or catenary [default: catenary, or the surrogate's]"),
]
TensionMethodOption = Annotated[
    str | None,
    typer.Option(help="lp, min_norm or closed_form [default: lp, or the surrogate's]"),
]
StaticsOption = Annotated[
    str | None,
    typer.Option(
        help="decoupled or coupled [default: the surrogate's, else on a service the robot "
        "revision's (its physics report), here decoupled]"
    ),
]
