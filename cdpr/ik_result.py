"""The answer of inverse kinematics, one row per pose (:func:`cdpr.statics.inverse_kinematics`
and the compiled kernels in :mod:`cdpr.compiled.ik` build it)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from cdpr.types import FloatArray, Rows

__all__ = ["IK_CABLE_COLUMNS", "IK_COLUMNS", "IK_FIELDS", "IKResult"]


@dataclass(frozen=True)
class IKResult(Rows):
    """Inverse kinematics of n poses and m cables. Rows whose status is not ``ok`` are NaN.

    Attributes
    ----------
    poses : (n, 3) array, m, or (n, 6), m and rad, for a platform robot
    status : (n,) str array
        ``ok``, ``infeasible``, ``invalid`` or ``not_converged``.
    chord_length : (n, m) array, m
        |A_i - P|.
    cable_length : (n, m) array, m
        L0, the unstrained length the winch pays out.
    sag_length : (n, m) array, m
        L0 - chord (what the paper's ANFIS predicts).
    max_deflection : (n, m) array, m
        Largest perpendicular distance between the cable and its chord.
    horizontal_tension : (n, m) array, N
    vertical_force : (n, m) array, N
        V, the vertical force with which the anchor holds the cable.
    tension_anchor, tension_effector : (n, m) arrays, N
    residual_force : (n,) array, N
        |sum of the cable forces on P + W|.
    residual_moment : (n,) array, N m
        |sum of the moments of the cable forces and of W about the platform's origin|; zero
        for a point mass.
    """

    poses: FloatArray
    status: np.ndarray
    chord_length: FloatArray
    cable_length: FloatArray
    sag_length: FloatArray
    max_deflection: FloatArray
    horizontal_tension: FloatArray
    vertical_force: FloatArray
    tension_anchor: FloatArray
    tension_effector: FloatArray
    residual_force: FloatArray
    residual_moment: FloatArray


IK_FIELDS = tuple(f.name for f in fields(IKResult))
# The (n, m) columns of a result, one value per pose and cable, in IKResult's order.
IK_CABLE_COLUMNS = (
    "chord_length",
    "cable_length",
    "sag_length",
    "max_deflection",
    "horizontal_tension",
    "vertical_force",
    "tension_anchor",
    "tension_effector",
)
# The numeric columns of a result, per pose: what the HTTP API and the CLI print (with status).
IK_COLUMNS = (*IK_CABLE_COLUMNS, "residual_force", "residual_moment")
