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

Gaussian memberships need no division by a sum of exponentials that may underflow:
nu[m] = exp(t_0^2 - t_m^2) / sum_m' exp(t_0^2 - t_m'^2), t_m = (x - mean_m) / (sqrt(2) sigma_m),
all t from one matrix product of [x, 1]; exp(0) = 1 needs no exponential, so a system with M
functions per input costs k (M - 1) exponentials per input and pose (the exponentials are most
of the time: about 7 ns each on the benchmark machine). Where a pose lies so far out that an
exponent overflows (or, for the other families, every membership of an input underflows), that
pose is evaluated by :func:`cdpr.anfis.engine.evaluate`, which handles it in the log domain,
so results equal it to rounding everywhere.

Large batches run in blocks of :data:`BLOCK` poses (arrays stay in cache) with BLAS pinned to
one thread (:func:`cdpr.anfis.threads.single_blas_thread`): these matrices are small, and a
second BLAS thread only waits on a busy core. Small batches (:data:`SMALL` poses or fewer) run
the same arithmetic without the block loop and without the thread limit, whose own cost
(tens of microseconds) would exceed the work.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cdpr.anfis import engine
from cdpr.anfis.membership import MembershipFamily
from cdpr.anfis.threads import single_blas_thread

FloatArray = NDArray[np.float64]

BLOCK = 2048
# Inputs above this magnitude go to engine.evaluate (ANFIS.predict checks): below it, and with
# Gaussian widths and centres within the bounds below, no intermediate can overflow.
MAX_INPUT = 1e100
_MAX_SCALE = 1e40
SMALL = 16
_UNDERFLOW = engine._UNDERFLOW
_HALF_SQRT = np.sqrt(0.5)
# Exponent differences from this up are left to engine.evaluate (exp would overflow).
_EXP_CAP = 700.0


class Predictor:
    """The arrays of one model's inference, prepared once (consequents, rules and premise are
    read when it is built; :meth:`cdpr.anfis.ANFIS.predict` rebuilds it when they change)."""

    def __init__(self, family: MembershipFamily, premise: list[FloatArray],
                 rules: NDArray[np.int64], consequents: FloatArray) -> None:
        self.family = family
        self.premise = premise
        self.rules = rules
        self.consequents = consequents
        self.k, n_rules, width = consequents.shape
        self.d = width - 1
        self.counts = [int(p.shape[1]) for p in premise]
        self.grid = (n_rules == int(np.prod(self.counts))
                     and np.array_equal(rules, engine.grid_rules(self.counts)))
        # (k, R / M_d, M_d (d + 1)): rules differing in the last input's function side by side.
        self.first = np.ascontiguousarray(consequents)
        if self.grid:
            self.first = self.first.reshape(self.k, -1, self.counts[-1] * width)
        self.gauss = self.grid and family.name == "gauss" and all(
            np.abs(p[..., 1]).min() * _MAX_SCALE > 1.0 and np.abs(p[..., 0]).max() < MAX_INPUT
            for p in premise)
        # t = (x - mean) sqrt(1/2) / sigma = [x, 1] @ linear.T for every (output, input,
        # function): (k, M_j) blocks of input 0, then of input 1, ...
        rows = []
        for j, params in enumerate(premise):
            block = np.zeros((self.k, params.shape[1], width))
            if self.gauss:
                scale = _HALF_SQRT / params[..., 1]
                block[..., j] = scale
                block[..., self.d] = -params[..., 0] * scale
            rows.append(block.reshape(-1, width))
        self.linear = np.concatenate(rows)
        self.offsets = np.cumsum([0] + [self.k * m for m in self.counts])
        # The small-batch path (Gaussian, as many functions on every input), sample axis first:
        # t (n, d, k, M) and the rule outputs (n, k, R) from one product with [x, 1].
        self.small = self.gauss and len(set(self.counts)) == 1
        both = np.concatenate([self.linear, consequents.reshape(-1, width)])
        self.small_slopes = np.ascontiguousarray(both[:, :self.d].T)
        self.small_constant = np.ascontiguousarray(both[:, self.d])
        self.small_split = self.linear.shape[0]
        self.small_shape = (self.d, self.k, self.counts[0])

    def __call__(self, X: FloatArray) -> FloatArray:
        """Outputs (k, n) at (n, d) finite inputs."""
        if not self.grid:
            return engine.evaluate(self.family, self.premise, self.rules, self.consequents, X)
        n = X.shape[0]
        if n <= SMALL:
            return self._small(X) if self.small else self._block(X)
        out = np.empty((self.k, n))
        with single_blas_thread():
            for start in range(0, n, BLOCK):
                stop = min(start + BLOCK, n)
                out[:, start:stop] = self._block(X[start:stop])
        return out

    def _small(self, X: FloatArray) -> FloatArray:
        """The Gaussian arithmetic of :meth:`_block` in a dozen numpy calls, for a few poses.

        A pose with an exponent of :data:`_EXP_CAP` or more is evaluated by
        :func:`engine.evaluate`; the others cannot overflow, so no floating-point state is
        switched (that alone costs microseconds)."""
        n, k = X.shape[0], self.k
        both = np.matmul(X, self.small_slopes)
        both += self.small_constant
        t = both[:, :self.small_split]
        np.square(t, out=t)
        t = t.reshape(n, *self.small_shape)
        nu = t[..., :1] - t
        bad = None
        if not nu.max() < _EXP_CAP:
            bad = ~(nu.reshape(n, -1).max(axis=1) < _EXP_CAP)
            nu[bad] = 0.0
        np.exp(nu, out=nu)
        nu /= nu.sum(axis=-1, keepdims=True)
        weights = nu[:, 0]
        for j in range(1, self.d):
            weights = (weights[..., None] * nu[:, j, :, None, :]).reshape(n, k, -1)
        rule_out = both[:, self.small_split:].reshape(n, k, -1, 1)
        out = np.matmul(weights[:, :, None, :], rule_out).reshape(n, k).T
        if bad is not None:
            out[:, bad] = engine.evaluate(self.family, self.premise, self.rules,
                                          self.consequents, X[bad])
        return out

    def _memberships(self, XaT: FloatArray) -> tuple[list[FloatArray], NDArray[np.bool_]]:
        """Per-input normalised memberships, d arrays (k, M_j, n), and the poses (n,) that
        must be evaluated otherwise (an overflow or underflow)."""
        n = XaT.shape[1]
        k = self.k
        nus = []
        if self.gauss:
            t = self.linear @ XaT
            np.square(t, out=t)
            bad = np.zeros(n, dtype=bool)
            for j, m in enumerate(self.counts):
                tj = t[self.offsets[j]:self.offsets[j + 1]].reshape(k, m, n)
                nu = np.empty((k, m, n))
                rest = nu[:, 1:]
                np.subtract(tj[:, :1], tj[:, 1:], out=rest)
                with np.errstate(over="ignore"):
                    np.exp(rest, out=rest)
                total = rest.sum(axis=1)
                total += 1.0
                np.divide(1.0, total, out=nu[:, 0])
                rest *= nu[:, :1]
                # inf / inf or an overflowed sum: evaluated in the log domain instead.
                bad |= ~np.isfinite(total).all(axis=0)
                nus.append(nu)
            return nus, bad
        bad = np.zeros(n, dtype=bool)
        for j, params in enumerate(self.premise):
            mu = self.family.evaluate(XaT[j], params[:, :, None, :])
            total = mu.sum(axis=1)
            bad |= ~(total > _UNDERFLOW).all(axis=0)
            mu /= total[:, None, :]
            nus.append(mu)
        return nus, bad

    def _block(self, X: FloatArray) -> FloatArray:
        n, d = X.shape
        k = self.k
        XaT = np.empty((d + 1, n))
        XaT[:d] = X.T
        XaT[d] = 1.0
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            nus, bad = self._memberships(XaT)
            last = nus[-1]
            # (k, M_d, d + 1, n): nu_d times [x, 1], then one batched matrix product.
            paired = last[:, :, None, :] * XaT[None, None]
            acc = np.matmul(self.first, paired.reshape(k, -1, n))
            for j in range(d - 2, -1, -1):
                nu = nus[j]
                m = self.counts[j]
                grouped = acc.reshape(k, -1, m, n)
                acc = grouped[:, :, 0] * nu[:, None, 0]
                for i in range(1, m):
                    acc += grouped[:, :, i] * nu[:, None, i]
        out = acc.reshape(k, n)
        if bad.any():
            out[:, bad] = engine.evaluate(self.family, self.premise, self.rules,
                                          self.consequents, X[bad])
        return out
