"""Named robot configurations. ``paper`` is Table I of the seed paper (docs/physics.md);
``cogiro`` is LIRMM's 6-DOF CoGiRo prototype with its rigid platform."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cdpr.robot import Cable, Platform, Robot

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


# CoGiRo's 8 chains: anchor A_i (world frame) and attachment b_i (platform frame), m.
COGIRO_ANCHORS = (
    (-7.175, -5.244, 5.462),
    (-7.316, -5.103, 5.472),
    (-7.303, 5.236, 5.476),
    (-7.161, 5.373, 5.485),
    (7.182, 5.348, 5.488),
    (7.323, 5.206, 5.499),
    (7.302, -5.133, 5.489),
    (7.161, -5.270, 5.497),
)
COGIRO_ATTACHMENTS = (
    (0.503, -0.493, 0.000),
    (-0.510, 0.351, 0.998),
    (-0.503, -0.270, 0.000),
    (0.496, 0.356, 1.000),
    (-0.503, 0.493, 0.000),
    (0.500, -0.340, 0.999),
    (0.502, 0.275, 0.000),
    (-0.505, -0.346, 0.998),
)
COGIRO_CENTER_OF_MASS = (0.0, 0.0, 0.2)
COGIRO_WORKSPACE_BOX = ((-5.0, -3.5, 0.5), (5.0, 3.5, 3.5))


def cogiro() -> Robot:
    """CoGiRo (LIRMM): a 15 x 11 x 6 m suspended frame, 8 cables, a rigid 6-DOF platform.

    Geometry: the CoGiRo robot file of WireX/WireLib (Fraunhofer IPA, MIT licence; public copy
    ``gldkhoward/WireX``, ``wirex-master/config/robots/CoGiRo.wcrfx``), "Geometric Data of
    CoGiRo Prototype at LIRMM, according to CableCon2014 paper by Berti, Merlet, Caricato":
    the anchors and platform attachment points of its 8 chains, unchanged (m).

    Values from the same file: platform mass 25 kg; cable "defaultCable" of radius 6 mm
    (diameter 12 mm), weight 0.023 kg/m, elasticity 1.1e11 Pa, hence
    EA = 1.1e11 Pa x pi x 0.006^2 m^2 = 12.44 MN; winch force f_max = 720 N, the upper
    tension limit (the cable's 40 kN breaking load is far above it).

    Chosen here: the lower tension limit, 10 N, keeps every cable taut with a margin over its
    own weight (about 2 N for a 9 m span of 0.023 kg/m) while the platform's 245 N weight,
    shared by eight cables, leaves room above it. The centre of mass: the file gives
    (0, 1.0, 0.2), which lies 0.5 m outside the platform's footprint (its attachments span
    x, y = +-0.5 m around 0); it is taken as (0, 0, 0.2), the attachments' centroid in x and y
    (within 4 mm) and the file's height. Workspace box (the file states none): x within
    +-5.0 m, y within +-3.5 m (about 70 % of the anchors' half-spans of 7.2 m and 5.2 m), and the
    platform's origin from 0.5 m to 3.5 m, 2 m below the anchors (its top attachments are 1 m
    above the origin).
    """
    return Robot(
        name="cogiro",
        anchors=np.array(COGIRO_ANCHORS),
        cable=Cable(
            linear_density=0.023, axial_stiffness=1.1e11 * np.pi * 0.006**2, diameter=0.012
        ),
        tension_limits=np.array([10.0, 720.0]),
        end_effector_mass=25.0,
        workspace_box=(np.array(COGIRO_WORKSPACE_BOX[0]), np.array(COGIRO_WORKSPACE_BOX[1])),
        platform=Platform(
            attachments=np.array(COGIRO_ATTACHMENTS),
            center_of_mass=np.array(COGIRO_CENTER_OF_MASS),
        ),
    )


PRESETS: dict[str, Callable[[], Robot]] = {
    "paper": paper,
    "paper-elastic": paper_elastic,
    "cogiro": cogiro,
}


def get(name: str) -> Robot:
    """The preset called ``name``; a ValueError lists the known names."""
    try:
        factory = PRESETS[name]
    except KeyError:
        raise ValueError(f"`preset` must be one of {sorted(PRESETS)}, got {name!r}") from None
    return factory()
