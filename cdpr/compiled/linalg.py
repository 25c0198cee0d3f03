"""The compiled scalar copies of :mod:`cdpr.linalg`'s 3 x 3 formulas, written in the same order
of operations as the numpy reference so that the kernels round exactly like it."""

from __future__ import annotations

from cdpr.compiled._jit import jit


@jit
def det3(
    a0: float,
    a1: float,
    a2: float,
    b0: float,
    b1: float,
    b2: float,
    c0: float,
    c1: float,
    c2: float,
) -> float:
    """:func:`cdpr.linalg.det3` of the columns a, b, c."""
    return a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2) + a2 * (b0 * c1 - b1 * c0)
