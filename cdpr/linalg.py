"""Closed-form 3 x 3 linear algebra, vectorised over a batch: the adjugate solve of a symmetric
3 x 3 system, Sylvester's test, determinants and the cofactor null vector of a 3 x 4 matrix.

The bounded solver's redundancy-one case (:mod:`cdpr.bounded.segment`) and forward kinematics
(:mod:`cdpr.forward`) solve millions of tiny systems; written out entry by entry they cost a few
elementwise operations on whole rows of poses instead of a LAPACK call per matrix. The compiled
kernels (:mod:`cdpr.compiled`) keep their own scalar copies of these formulas, in the same order
of operations, so that they round exactly like this reference.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cdpr.types import FloatArray

Symmetric3 = Sequence[FloatArray]  # the six entries s00, s01, s02, s11, s12, s22, each (k,)
# The (row, column) of each of those six entries.
SYMMETRIC3_ENTRIES = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def adjugate_symmetric3(s: Symmetric3) -> tuple[tuple[FloatArray, ...], FloatArray]:
    """The adjugate of symmetric 3 x 3 matrices (its six entries, as ``s``) and their
    determinants, from the six entries of each."""
    s00, s01, s02, s11, s12, s22 = s
    a00 = s11 * s22 - s12 * s12
    a01 = s02 * s12 - s01 * s22
    a02 = s01 * s12 - s02 * s11
    a11 = s00 * s22 - s02 * s02
    a12 = s01 * s02 - s00 * s12
    a22 = s00 * s11 - s01 * s01
    det = s00 * a00 + s01 * a01 + s02 * a02
    return (a00, a01, a02, a11, a12, a22), det


def solve_symmetric3(s: Symmetric3, r: FloatArray) -> tuple[FloatArray, FloatArray]:
    """x (k, 3) with S x = r for symmetric 3 x 3 matrices S given by their six entries, by the
    adjugate; and det S (k,). Where det S is 0 the solution is NaN."""
    (a00, a01, a02, a11, a12, a22), det = adjugate_symmetric3(s)
    inv = 1.0 / np.where(det != 0, det, np.nan)
    x = np.empty_like(r)
    x[:, 0] = (a00 * r[:, 0] + a01 * r[:, 1] + a02 * r[:, 2]) * inv
    x[:, 1] = (a01 * r[:, 0] + a11 * r[:, 1] + a12 * r[:, 2]) * inv
    x[:, 2] = (a02 * r[:, 0] + a12 * r[:, 1] + a22 * r[:, 2]) * inv
    return x, det


def positive_definite3(s: Symmetric3) -> np.ndarray:
    """Sylvester's criterion: all leading principal minors > 0."""
    s00, s01, s02, s11, s12, s22 = s
    minor2 = s00 * s11 - s01 * s01
    det = (
        s00 * (s11 * s22 - s12 * s12)
        - s01 * (s01 * s22 - s12 * s02)
        + s02 * (s01 * s12 - s11 * s02)
    )
    return (s00 > 0) & (minor2 > 0) & (det > 0)


def det3(c0: FloatArray, c1: FloatArray, c2: FloatArray) -> FloatArray:
    """Determinants of 3 x 3 matrices given as columns of shape (3, ...)."""
    return (
        c0[0] * (c1[1] * c2[2] - c1[2] * c2[1])
        + c0[1] * (c1[2] * c2[0] - c1[0] * c2[2])
        + c0[2] * (c1[0] * c2[1] - c1[1] * c2[0])
    )


def cofactor_null_vector(A: FloatArray) -> FloatArray:
    """The null vectors (4, ...) of 3 x 4 matrices A (3, 4, ...) by cofactors, not normalised:
    their length is zero exactly where A has rank below 3 (to rounding)."""
    c0, c1, c2, c3 = (A[:, j] for j in range(4))
    null = np.empty((4, *A.shape[2:]))
    null[0] = det3(c1, c2, c3)
    null[1] = -det3(c0, c2, c3)
    null[2] = det3(c0, c1, c3)
    null[3] = -det3(c0, c1, c2)
    return null
