"""Named robot configurations. ``paper`` is Table I of the seed paper (docs/physics.md)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cdpr.robot import Cable, Robot

PAPER_ANCHORS = ((4.0, 4.0, 4.0), (-4.0, 4.0, 4.0), (-4.0, -4.0, 4.0), (4.0, -4.0, 4.0))
PAPER_WORKSPACE_BOX = ((-3.5, -3.5, 0.2), (3.5, 3.5, 3.0))


def paper() -> Robot:
    """The seed's 8 x 8 x 4 m frame, 100 kg end effector, 8 mm inextensible steel rope."""
    return Robot(
        name="paper",
        anchors=np.array(PAPER_ANCHORS),
        cable=Cable(linear_density=0.24, axial_stiffness=None, diameter=0.008),
        tension_limits=np.array([80.0, 3000.0]),
        end_effector_mass=100.0,
        workspace_box=(np.array(PAPER_WORKSPACE_BOX[0]), np.array(PAPER_WORKSPACE_BOX[1])),
    )


def paper_elastic() -> Robot:
    """``paper`` with an elastic rope, EA = 2.5 MN."""
    base = paper()
    return base.with_changes(
        name="paper-elastic",
        cable=Cable(linear_density=0.24, axial_stiffness=2.5e6, diameter=0.008),
    )


PRESETS: dict[str, Callable[[], Robot]] = {"paper": paper, "paper-elastic": paper_elastic}


def get(name: str) -> Robot:
    """The preset called ``name``; a ValueError lists the known names."""
    try:
        factory = PRESETS[name]
    except KeyError:
        raise ValueError(f"`preset` must be one of {sorted(PRESETS)}, got {name!r}") from None
    return factory()
