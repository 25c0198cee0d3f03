"""The straight geometry of a batch of poses and its per-cable constants.

:class:`Cables` holds the lengths and properties of k rows of m cables, :class:`Chords` the
vectors from each pose to every anchor; :func:`least_norm_tensions` the straight cables'
least-norm tensions that hold the load.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdpr.linalg import SYMMETRIC3_ENTRIES, solve_symmetric3
from cdpr.types import FloatArray


@dataclass(frozen=True)
class Cables:
    """Per-cable constants of a batch: lengths and properties, all (k, m)."""

    L0: FloatArray
    w: FloatArray
    inv_ea: FloatArray

    def take(self, rows: np.ndarray) -> Cables:
        return Cables(self.L0[rows], self.w[rows], self.inv_ea[rows])


@dataclass(frozen=True)
class Chords:
    """Straight geometry from P (k, 3) to every anchor: components, spans, unit vectors (k, m)."""

    dx: FloatArray
    dy: FloatArray
    dz: FloatArray
    chord: FloatArray
    d: FloatArray
    ex: FloatArray  # horizontal unit vector toward the anchor
    ey: FloatArray

    def take(self, rows: np.ndarray) -> Chords:
        return Chords(
            self.dx[rows],
            self.dy[rows],
            self.dz[rows],
            self.chord[rows],
            self.d[rows],
            self.ex[rows],
            self.ey[rows],
        )


def chords(anchors: FloatArray, P: FloatArray) -> Chords:
    dx = anchors[:, 0] - P[:, 0:1]
    dy = anchors[:, 1] - P[:, 1:2]
    dz = anchors[:, 2] - P[:, 2:3]
    d = np.sqrt(dx * dx + dy * dy)
    safe = np.where(d > 0, d, np.inf)
    return Chords(dx, dy, dz, np.sqrt(d * d + dz * dz), d, dx / safe, dy / safe)


def least_norm_tensions(
    wrench: FloatArray, c: Chords
) -> tuple[FloatArray, FloatArray, tuple[FloatArray, ...]]:
    """Least-norm straight-cable tensions (k, m) with U tau = -W, U = [u_1 ... u_m], by the
    3 x 3 normal equations; and the unit vectors u (k, 3, m) and U U^T (six entries)."""
    u = np.stack([c.dx / c.chord, c.dy / c.chord, c.dz / c.chord], axis=1)
    gram = tuple(np.einsum("kj,kj->k", u[:, i], u[:, j]) for i, j in SYMMETRIC3_ENTRIES)
    y, _ = solve_symmetric3(gram, np.broadcast_to(-wrench, (u.shape[0], 3)).copy())
    return np.einsum("kij,ki->kj", u, y), u, gram
