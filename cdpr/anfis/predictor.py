"""Fast inference of grid-partition ANFIS systems: what ``ANFIS.predict`` runs.

:func:`cdpr.anfis.engine.evaluate` builds every rule's firing strength, (k, R, n), by gathering
and multiplying memberships, then contracts it with the consequents. On a grid partition (every
model ``fit`` makes) the normalised firing strengths factor: w_r / sum(w) = prod_j nu_j[r_j],
with nu_j = mu_j / sum_m mu_j the per-input normalised memberships. So

    y = sum_{m_1..m_d} nu_1[m_1] ... nu_d[m_d] (C[m_1..m_d, :d] @ x + C[m_1..m_d, d])

is contracted one input at a time, last input first: the consequents of the rules that differ
only in the last input's function, (k, R / M_d, M_d (d + 1)), times the (k, M_d (d + 1), n)
product of nu_d and [x, 1] (one batched matrix product), then the other inputs' nu_j one by
one, each a multiply-and-add over M_j slices. No (k, R, n) array is ever formed.

Gaussian memberships are taken relative to the input's first function: mu_m / mu_0 = exp(t_0^2 -
t_m^2), t_m = (x - mean_m) / (sqrt(2) sigma_m), and t_0^2 - t_m^2 is a quadratic in x, evaluated
elementwise as (a u + b) u + c in u = x - centre (the middle of the input's training range when
the model gives it); exp(0) = 1 needs no exponential, so a system with M functions per input
costs k (M - 1) exponentials per input and pose. The exponentials are most of the time (about 5
to 7 ns each here: numpy has no vectorised float64 exp without AVX-512), and they are what keeps
the prediction within a few times the exact IK's cost rather than the 10x aimed at. The
contraction runs on these unnormalised weights and divides once by the product of the per-input
sums. A pose whose exponents are too large for that product (or, for the other families, whose
memberships of an input all underflow) is evaluated by :func:`cdpr.anfis.engine.evaluate`, which
handles it in the log domain, so the results equal it to rounding everywhere
(tests/cdpr/anfis/test_blocks.py: 1e-12 of the output's scale).

Batches of more than :data:`BLOCK` poses run in blocks of that many (arrays stay in cache) with
BLAS pinned to one thread (:func:`cdpr.anfis.threads.single_blas_thread`): these matrices are
small, and a second BLAS thread only waits on a busy core (the general kernel, unpinned, took
4 times as long at 100,000 poses on the loaded benchmark machine). Smaller batches do not enter
the limit, whose own cost (about 13 microseconds) would exceed the gain.

Every batch size runs the same arithmetic in the same order (elementwise operations and one
batched matrix product per block), so, as with the general kernel, metrics computed in blocks
of rows equal those of the whole array to the bit on the models tests/reliability checks (BLAS
may still round a product of other shapes differently). Up to :data:`SMALL` poses of a
Gaussian system with as many functions on every input take :meth:`Predictor._few`, which forms
the rule weights whole: the same mathematics in a dozen numpy calls, equal to rounding.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from cdpr.anfis import engine
from cdpr.anfis.membership import MembershipFamily
from cdpr.anfis.threads import single_blas_thread
from cdpr.compiled import switch as compiled
from cdpr.types import FloatArray

BLOCK = 2048
# Up to this many poses (a control loop's one pose) the rule weights are formed whole, (R, k, n),
# in a dozen numpy calls: a few microseconds of work against the block path's tens of calls.
SMALL = 16
# Up to this many poses the compiled kernel (cdpr.compiled.anfis) evaluates them; above, the
# block path's vectorised exponentials are quicker than the kernel's scalar ones.
COMPILED_POSES = 128
# Inputs above this magnitude go to engine.evaluate (ANFIS.predict checks): below it, and with
# Gaussian widths and centres within the bounds below, no intermediate can overflow.
MAX_INPUT = 1e100
_MAX_SCALE = 1e40
_UNDERFLOW = engine._UNDERFLOW
# The large-batch path multiplies the d inputs' sums of exponentials before dividing by the
# product: each below exp(690 / d) keeps it finite; a pose above is left to engine.evaluate.
_EXP_LIMIT_LOG = 690.0


class Predictor:
    """The arrays of one model's inference, prepared once (consequents, rules and premise are
    read when it is built; :meth:`cdpr.anfis.ANFIS.predict` rebuilds it when they change)."""

    def __init__(
        self,
        family: MembershipFamily,
        premise: list[FloatArray],
        rules: NDArray[np.int64],
        consequents: FloatArray,
        centres: FloatArray | None = None,
    ) -> None:
        self.family = family
        self.premise = premise
        self.rules = rules
        self.consequents = consequents
        self.k, n_rules, width = consequents.shape
        self.d = width - 1
        self.counts = [int(p.shape[1]) for p in premise]
        self.grid = n_rules == int(np.prod(self.counts)) and np.array_equal(
            rules, engine.grid_rules(self.counts)
        )
        # (k, R / M_d, M_d (d + 1)): rules differing in the last input's function side by side.
        self.first = np.ascontiguousarray(consequents)
        if self.grid:
            self.first = self.first.reshape(self.k, -1, self.counts[-1] * width)
        self.gauss = (
            self.grid
            and family.name == "gauss"
            and all(
                np.abs(p[..., 1]).min() * _MAX_SCALE > 1.0 and np.abs(p[..., 0]).max() < MAX_INPUT
                for p in premise
            )
        )
        # exp(t_0^2 - t_m^2) for m >= 1, t_0^2 - t_m^2 = (a u + b) u + c
        # in u = x - centre (``centres``, by default the middle of the input's functions, so
        # that the terms stay small), coefficients a, b, c of shape (M - 1, k, 1).
        self.limit = np.exp(_EXP_LIMIT_LOG / max(self.d, 1))
        self.centres = np.zeros(self.d)
        self.quadratic = []
        for j, params in enumerate(premise):
            means, widths = params[..., 0], params[..., 1]
            if centres is not None and abs(float(centres[j])) < MAX_INPUT:
                self.centres[j] = centres[j]
            elif self.gauss:
                self.centres[j] = 0.5 * (means.min() + means.max())
            with np.errstate(all="ignore"):
                w2 = 0.5 / widths**2 if self.gauss else np.zeros_like(widths)
            cm = means - self.centres[j]
            # t_m^2 = w2_m (u - c_m)^2 = w2_m u^2 - 2 w2_m c_m u + w2_m c_m^2
            a = w2[:, :1] - w2[:, 1:]
            b = -2.0 * (w2[:, :1] * cm[:, :1] - w2[:, 1:] * cm[:, 1:])
            c = w2[:, :1] * cm[:, :1] ** 2 - w2[:, 1:] * cm[:, 1:] ** 2
            self.quadratic.append(np.stack([a.T, b.T, c.T])[..., None])  # (3, M - 1, k, 1)
        self.small = self.gauss and len(set(self.counts)) == 1
        # (3, d, M - 1, k, 1) for inputs with as many functions each, all in one call
        self.quadratic_stack = (
            np.stack(self.quadratic, axis=1) if self.small else np.zeros((3, 0, 0, 0, 1))
        )
        self._compiled = _compiled_arrays(self)
        self._kernels: tuple[Any, Any] | None = None  # the compiled kernel, on first use

    def __call__(self, X: FloatArray) -> FloatArray:
        """Outputs (k, n) at (n, d) finite inputs."""
        if not self.grid:
            return engine.evaluate(self.family, self.premise, self.rules, self.consequents, X)
        n = X.shape[0]
        if n <= COMPILED_POSES and self._compiled is not None and compiled.enabled():
            return self._kernel(X)
        if n <= SMALL and self.small:
            return self._few(X)
        if n <= BLOCK:
            return self._block(X)
        out = np.empty((self.k, n))
        with single_blas_thread():
            for start in range(0, n, BLOCK):
                stop = min(start + BLOCK, n)
                out[:, start:stop] = self._block(X[start:stop])
        return out

    def _kernel(self, X: FloatArray) -> FloatArray:
        """The compiled evaluation (:mod:`cdpr.compiled.anfis`), the same flagged poses sent to
        :func:`cdpr.anfis.engine.evaluate`."""
        arrays = self._compiled
        assert arrays is not None
        if self._kernels is None:
            from cdpr.compiled import anfis
            from cdpr.compiled._jit import c_array

            self._kernels = (anfis.gauss_grid if self.gauss else anfis.bell_grid, c_array)
        kernel: Any = self._kernels[0]
        X = self._kernels[1](X)
        first, counts, consequents, rules = arrays
        if self.gauss:
            full = kernel(X, self.centres, first, counts, consequents, rules, self.limit)
        else:
            full = kernel(X, first, counts, consequents, rules, _UNDERFLOW)
        out = full[: self.k]
        if full[self.k].any():
            bad = full[self.k] != 0.0
            out[:, bad] = engine.evaluate(
                self.family, self.premise, self.rules, self.consequents, X[bad]
            )
        return out

    def _memberships(self, X: FloatArray) -> tuple[list[FloatArray], FloatArray, NDArray[np.bool_]]:
        """Per-input membership weights, d arrays (M_j, k, n), proportional to the normalised
        memberships with the factor 1 / D (k, n) common to all rules, and the poses (n,)
        that must be evaluated otherwise (an exponent too large, or memberships that all
        underflow)."""
        n = X.shape[0]
        k = self.k
        weights = []
        bad = np.zeros(n, dtype=bool)
        if self.small:
            return self._equal_memberships(X)
        if self.gauss:
            # Function 0 of every input has weight exp(0) = 1, the others exp(t_0^2 - t_m^2),
            # a quadratic in u = x - centre.
            denominator = np.ones((k, n))
            for j, m in enumerate(self.counts):
                u = X[:, j] - self.centres[j]
                a, b, c = self.quadratic[j]
                w = np.empty((m, k, n))
                w[0] = 1.0
                rest = w[1:]
                # (a u + b) u + c elementwise: the same bits whatever the number of outputs.
                np.multiply(a, u, out=rest)
                rest += b
                rest *= u
                rest += c
                np.exp(rest, out=rest)
                total = w[1:].sum(axis=0)
                total += 1.0
                bad |= ~(total < self.limit).all(axis=0)
                denominator *= total
                weights.append(w)
            return weights, denominator, bad
        for j, params in enumerate(self.premise):
            mu = self.family.evaluate(X[:, j], params.transpose(1, 0, 2)[:, :, None, :])
            total = mu.sum(axis=0)
            bad |= ~(total > _UNDERFLOW).all(axis=0)
            mu /= total
            weights.append(mu)
        return weights, np.ones((k, n)), bad

    def _equal_memberships(
        self, X: FloatArray
    ) -> tuple[list[FloatArray], FloatArray, NDArray[np.bool_]]:
        """:meth:`_memberships` of Gaussian systems with M functions on every input, all
        inputs in each numpy call (one batched product, one exp, one sum)."""
        w, total = self._equal_weights(X)
        bad = ~(total < self.limit).all(axis=(0, 1))
        return list(w), total.prod(axis=0), bad

    def _equal_weights(self, X: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Every input's membership weights (d, M, k, n) relative to its first function, and
        their sums (d, k, n), for Gaussian systems with M functions on every input."""
        n, d = X.shape
        u = (X - self.centres).T[:, None, None, :]  # (d, 1, 1, n)
        a, b, c = self.quadratic_stack
        w = np.empty((d, self.counts[0], self.k, n))
        w[:, 0] = 1.0
        rest = w[:, 1:]
        np.multiply(a, u, out=rest)
        rest += b
        rest *= u
        rest += c
        np.exp(rest, out=rest)
        total = rest.sum(axis=1)
        total += 1.0
        return w, total

    def _few(self, X: FloatArray) -> FloatArray:
        """A few poses of a Gaussian grid system with M functions on every input: every rule's
        weight (R, k, n) as the outer product of the inputs' weights, the consequents' outputs
        (k, R, n) as one matrix product, and their weighted mean. The same mathematics as
        :meth:`_block` (rounded in another order: equal to 1e-13 of the output's scale)."""
        n, d = X.shape
        k = self.k
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            w, total = self._equal_weights(X)
            # NaN fails the comparison too; the per-pose test only when something is off
            bad = None if total.max() < self.limit else ~(total < self.limit).all(axis=(0, 1))
            weights = w[0]
            for j in range(1, d):  # rule r = (m_0, ..., m_{d-1}), the last input fastest
                weights = (weights[:, None] * w[j][None]).reshape(-1, k, n)
            XaT = np.empty((d + 1, n))
            XaT[:d] = X.T
            XaT[d] = 1.0
            outputs = np.matmul(self.consequents, XaT)  # (k, R, n)
            out = np.einsum("rkn,krn->kn", weights, outputs)
            out /= total.prod(axis=0)
        if bad is not None and bad.any():
            out[:, bad] = engine.evaluate(
                self.family, self.premise, self.rules, self.consequents, X[bad]
            )
        return out

    def _block(self, X: FloatArray) -> FloatArray:
        n, d = X.shape
        k = self.k
        XaT = np.empty((d + 1, n))
        XaT[:d] = X.T
        XaT[d] = 1.0
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            weights, denominator, bad = self._memberships(X)
            # (k, M_d, d + 1, n): the last input's weights times [x, 1], then one batched
            # matrix product with the consequents.
            paired = np.empty((k, self.counts[-1], d + 1, n))
            for m, w in enumerate(weights[-1]):
                np.multiply(w[:, None, :], XaT[None], out=paired[:, m])
            acc = np.matmul(self.first, paired.reshape(k, -1, n))
            for j in range(d - 2, -1, -1):
                w = weights[j]
                grouped = acc.reshape(k, -1, self.counts[j], n)
                acc = grouped[:, :, 0] * w[0][:, None, :]
                term = np.empty_like(acc)
                for i in range(1, self.counts[j]):
                    np.multiply(grouped[:, :, i], w[i][:, None, :], out=term)
                    acc += term
            out = acc.reshape(k, n)
            out /= denominator
        if bad.any():
            out[:, bad] = engine.evaluate(
                self.family, self.premise, self.rules, self.consequents, X[bad]
            )
        return out


def _compiled_arrays(
    predictor: Predictor,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The arrays the compiled kernels take after the inputs: Gaussian grid systems (quadratic
    (d, 3, M - 1, k), counts, consequents, rules), bell grid systems (premise (d, M, k, 3),
    counts, consequents, rules); None for the others (the numpy path)."""
    if not (compiled.AVAILABLE and predictor.grid):
        return None
    counts = np.asarray(predictor.counts, dtype=np.int64)
    largest = int(counts.max())
    # copies: C-contiguous and writable, as the kernels are compiled for them
    consequents = np.array(predictor.consequents, dtype=np.float64, order="C")
    rules = np.array(predictor.rules, dtype=np.int64, order="C")
    k, d = predictor.k, predictor.d
    if predictor.gauss:
        quadratic = np.zeros((d, 3, max(largest - 1, 1), k))
        for j, q in enumerate(predictor.quadratic):
            quadratic[j, :, : q.shape[1]] = q[..., 0]
        return quadratic, counts, consequents, rules
    if predictor.family.name == "gbell":
        premise = np.ones((d, largest, k, 3))
        for j, params in enumerate(predictor.premise):  # (k, M_j, 3)
            premise[j, : params.shape[1]] = params.transpose(1, 0, 2)
        return premise, counts, consequents, rules
    return None
