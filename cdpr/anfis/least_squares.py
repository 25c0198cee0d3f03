"""The consequent least squares of the hybrid rule, batched over k systems, block by block.

The design matrix of the consequents has one row per sample; it is never formed whole. Each
block of rows adds its part of the normal equations (A^T A, A^T y) to an accumulator
(:class:`NormalEquations`), so memory is bounded by the block and by (rules (inputs + 1))² per
output whatever the number of rows.
"""

from __future__ import annotations

import numpy as np

from cdpr.types import FloatArray


class LeastSquares:
    """Batched least squares for the consequents, in standardised input coordinates.

    Solving in (x - mean) / std keeps the normal equations well conditioned whatever the units;
    the solution is mapped back to raw coordinates. A ridge of ``regularization`` times the mean
    diagonal (and at least 1e-12) makes rules that never fire get zero consequents instead of a
    singular system; one step of iterative refinement on the accumulated system recovers the
    accuracy that the first solve loses.
    """

    def __init__(self, X: FloatArray, regularization: float) -> None:
        self.mean = X.mean(axis=0)
        # Column by column: a temporary of one column, not of the whole data.
        self.scale = np.array([X[:, j].std() for j in range(X.shape[1])])
        self.regularization = regularization
        self._buffer: FloatArray | None = None

    def design(self, normalized: FloatArray, X: FloatArray) -> FloatArray:
        """The block's transposed design matrix, (k, (d + 1) R, m), from its (k, R, m)
        normalised firing strengths and (m, d) inputs (a buffer reused from block to block:
        do not keep it across calls)."""
        k, R, m = normalized.shape
        d = X.shape[1]
        if self._buffer is None or self._buffer.shape != (k, d + 1, R, m):
            self._buffer = np.empty((k, d + 1, R, m))
        standardised = (X - self.mean) / self.scale
        np.multiply(
            standardised.T[None, :, None, :], normalized[:, None, :, :], out=self._buffer[:, :d]
        )
        self._buffer[:, d] = normalized
        return self._buffer.reshape(k, (d + 1) * R, m)

    def normal_equations(self, k: int, n_rules: int, d: int) -> NormalEquations:
        """An empty accumulator for k systems of ``n_rules`` rules on d inputs."""
        return NormalEquations(self, k, (d + 1) * n_rules)

    def to_raw(self, scaled: FloatArray) -> FloatArray:
        """Map consequents from standardised to raw input coordinates, (k, R, d + 1)."""
        slopes = scaled[..., :-1] / self.scale
        offset = scaled[..., -1] - (slopes * self.mean).sum(axis=-1)
        return np.concatenate([slopes, offset[..., None]], axis=-1)


class NormalEquations:
    """A^T A and A^T y of the consequents' least squares, summed over blocks of rows."""

    def __init__(self, owner: LeastSquares, k: int, size: int) -> None:
        self.owner = owner
        self.gram = np.zeros((k, size, size))
        self.rhs = np.zeros((k, size))
        self.system: FloatArray | None = None
        self.ridge = np.zeros(k)

    def add(self, design_t: FloatArray, targets: FloatArray) -> None:
        """Add a block: its (k, size, m) transposed design and (k, m) targets."""
        self.gram += np.matmul(design_t, design_t.transpose(0, 2, 1))
        self.rhs += np.matmul(design_t, targets[..., None])[..., 0]

    def solve(self) -> FloatArray:
        """First solution in standardised coordinates, (k, size, 1), of the ridged system
        (kept for :meth:`refine` and :meth:`solve_system`)."""
        size = self.gram.shape[1]
        ridge = np.maximum(
            self.owner.regularization * np.trace(self.gram, axis1=1, axis2=2) / size, 1e-12
        )
        system = self.gram.copy()
        system[:, np.arange(size), np.arange(size)] += ridge[:, None]
        self.system, self.ridge = system, ridge
        return np.asarray(np.linalg.solve(system, self.rhs[..., None]))

    def residual_product(
        self, design_t: FloatArray, targets: FloatArray, theta: FloatArray
    ) -> FloatArray:
        """A block's A^T (y - A theta), (k, size, 1): the refinement's right-hand side, from
        the residual itself (not from A^T A, whose forming loses the digits to recover)."""
        residual = targets[:, None, :] - np.matmul(theta.transpose(0, 2, 1), design_t)
        return np.asarray(np.matmul(design_t, residual.transpose(0, 2, 1)))

    def refine(self, theta: FloatArray, residual_product: FloatArray) -> FloatArray:
        """One step of iterative refinement from A^T (y - A theta) summed over the blocks;
        the consequents (k, R, d + 1) in raw input coordinates."""
        assert self.system is not None
        correction = residual_product - self.ridge[:, None, None] * theta
        theta = theta + np.linalg.solve(self.system, correction)
        k = theta.shape[0]
        q = self.owner.mean.shape[0] + 1  # the d inputs and the constant
        scaled = theta[..., 0].reshape(k, q, -1).transpose(0, 2, 1)
        return self.owner.to_raw(scaled)

    def solve_system(self, rhs: FloatArray) -> FloatArray:
        """(A^T A + ridge)^-1 rhs for (k, size, p) right-hand sides, after :meth:`solve`."""
        assert self.system is not None
        return np.asarray(np.linalg.solve(self.system, rhs))
