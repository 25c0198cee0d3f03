"""The result of forward kinematics (:class:`FKResult`) and its input, the cable lengths."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from cdpr.robot import Robot
from cdpr.types import FloatArray, Rows


@dataclass(frozen=True)
class FKResult(Rows):
    """Forward kinematics of n sets of m cable lengths. Rows whose status is not ``ok`` are NaN.

    Attributes
    ----------
    poses : (n, 3) array, m
        Where the end effector settles.
    status : (n,) str array
        ``ok``, ``not_converged``, ``invalid`` (a NaN, infinite, zero or negative length) or
        ``unreachable`` (the inextensible cables cannot all reach one point).
    cable_length : (n, m) array, m
        The unstrained lengths L0 that were given.
    chord_length : (n, m) array, m
        |A_i - P| at the pose found.
    sag_length : (n, m) array, m
        L0 - chord.
    length_residual : (n, m) array, m
        The chord minus the distance the cable spans (the catenary's end-to-end distance, or the
        stretched length of a straight cable): zero to rounding at an exact equilibrium; for
        inextensible straight cables the least-squares misfit, and for slack elastic straight
        cables their slack (negative).
    horizontal_tension, vertical_force : (n, m) arrays, N
        H and the anchor's vertical force V, as in :class:`cdpr.statics.IKResult`.
    tension_anchor, tension_effector : (n, m) arrays, N
        For straight cables both are the cable's tension (for inextensible ones the least-norm
        tensions, which can be negative: that cable would have to push).
    residual_force : (n,) array, N
        |sum of the cable forces on P + W|.
    within_limits : (n,) bool array
        Every cable's tension along its length is within the robot's ``tension_limits``
        (reported, not enforced: the effector settles where its lengths put it).
    """

    poses: FloatArray
    status: np.ndarray
    cable_length: FloatArray
    chord_length: FloatArray
    sag_length: FloatArray
    length_residual: FloatArray
    horizontal_tension: FloatArray
    vertical_force: FloatArray
    tension_anchor: FloatArray
    tension_effector: FloatArray
    residual_force: FloatArray
    within_limits: np.ndarray


FK_FIELDS = tuple(f.name for f in fields(FKResult))
# The columns of a result besides ``status``: what an HTTP route would return by default.
FK_COLUMNS = tuple(name for name in FK_FIELDS if name != "status")


def as_cable_lengths(robot: Robot, cable_lengths: ArrayLike) -> FloatArray:
    """Normalise (m,) or (n, m) lengths to a float (n, m) array; a wrong shape is a ValueError
    naming ``cable_lengths``. Non-finite and negative values are kept (status ``invalid``)."""
    m = robot.n_cables
    try:
        array = np.asarray(cable_lengths, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"`cable_lengths` must be an array of numbers of shape ({m},) or (n, {m})"
        ) from None
    if array.ndim == 1 and array.shape[0] == m:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != m:
        raise ValueError(
            f"`cable_lengths` must have shape ({m},) or (n, {m}) for a robot with "
            f"{m} cables, got {array.shape}"
        )
    return array
