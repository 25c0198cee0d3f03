"""Array kernels of a first-order Sugeno ANFIS, batched over k independent systems.

A system with d inputs, M_j membership functions on input j, R rules and k outputs is held as

- ``premise``: a list of d arrays, ``premise[j]`` of shape (k, M_j, n_params);
- ``rules``: (R, d) int array, ``rules[r, j]`` the membership function of input j in rule r;
- ``consequents``: (k, R, d + 1) array, rule r's output ``consequents[.., r, :d] @ x + [.., r, d]``.

Layer by layer (Jang 1993): memberships, product t-norm firing strengths w_r, normalisation
w_r / sum(w), linear rule outputs f_r, weighted sum. Intermediate arrays put the sample axis
last, (k, R, n), so that numpy's inner loops run along the long axis. These functions are the
numeric layer under :class:`cdpr.anfis.ANFIS`; they loop over inputs (d is small), never over
samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cdpr.anfis.membership import MembershipFamily
from cdpr.types import FloatArray

IntArray = NDArray[np.int64]

# Below this total firing strength a sample is recomputed in the log domain (a softmax of log w),
# which is the same quantity without underflow: a point far from every rule still gets the
# output of its nearest rules instead of 0/0.
_UNDERFLOW = 1e-200


class Scratch:
    """Named scratch arrays, reused across calls.

    Training repeats the same large temporaries every epoch; allocating them afresh costs more
    than the arithmetic (page faults), so the hot loop passes one of these, which keeps them.
    """

    def __init__(self) -> None:
        self._arrays: dict[str, FloatArray] = {}

    def array(self, name: str, shape: tuple[int, ...]) -> FloatArray:
        """The array ``name`` of this shape (its contents are whatever the last use left)."""
        array = self._arrays.get(name)
        if array is None or array.shape != shape:
            array = self._arrays[name] = np.empty(shape)
        return array


def _buffer(scratch: Scratch | None, name: str, shape: tuple[int, ...]) -> FloatArray:
    """A scratch array: ``scratch``'s when given, else a new one."""
    return np.empty(shape) if scratch is None else scratch.array(name, shape)


@dataclass
class Firing:
    """Normalised firing strengths of k grid-partition systems on n samples, for learning.

    On a grid the firing strengths are an outer product of memberships, so the normalised ones
    are the outer product of the per-input normalised memberships nu_j = mu_j / sum_m mu_j.

    Attributes
    ----------
    normalized : (k, R, n) array, w_r / sum(w) per sample (sums to 1 over R).
    nu : list of d (k, M_j, n) arrays, per-input normalised memberships.
    sums : list of d (k, n) arrays, sum over m of mu_j (1 where ``dead``).
    dead : (k, n) bool, samples where some input's memberships all underflowed; there nu_j is
        a softmax of the log memberships (the limit) and no gradient flows.
    dmu : list of d (n_params, k, M_j, n) arrays, membership derivatives in their parameters
        (empty unless requested).
    """

    normalized: FloatArray
    nu: list[FloatArray]
    sums: list[FloatArray]
    dead: NDArray[np.bool_]
    dmu: list[FloatArray]


def _memberships(
    family: MembershipFamily, params: FloatArray, x: FloatArray, with_grad: bool
) -> tuple[FloatArray, FloatArray | None]:
    """(k, M, n) memberships of (n,) values under (k, M, n_params) parameters (and derivatives)."""
    p = params[:, :, None, :]
    if with_grad:
        return family.gradient(x, p)
    return family.evaluate(x, p), None


def _outer(factors: list[FloatArray], out: FloatArray | None = None) -> FloatArray:
    """Outer product over the function axes of (k, M_j, n) arrays, (k, prod M_j, n)."""
    k, n = factors[0].shape[0], factors[0].shape[-1]
    result = factors[0]
    for i, f in enumerate(factors[1:], start=1):
        shape = (k, result.shape[1], f.shape[1], n)
        last = i == len(factors) - 1
        dest = out.reshape(shape) if (last and out is not None) else np.empty(shape)
        np.multiply(result[:, :, None, :], f[:, None, :, :], out=dest)
        result = dest.reshape(k, -1, n)
    if out is not None and len(factors) == 1:
        np.copyto(out, result)
        return out
    return result


def fire(
    family: MembershipFamily,
    premise: list[FloatArray],
    X: FloatArray,
    *,
    with_grad: bool = False,
    scratch: Scratch | None = None,
) -> Firing:
    """Memberships and normalised firing strengths of grid-partition systems.

    The rules are every combination of one function per input, in :func:`grid_rules` order.

    Parameters
    ----------
    family : the membership family of every input.
    premise : list of d (k, M_j, n_params) arrays.
    X : (n, d) array of inputs.
    with_grad : also return the membership derivatives.
    scratch : scratch arrays reused between calls (the returned arrays live in it).
    """
    k, n = premise[0].shape[0], X.shape[0]
    nus: list[FloatArray] = []
    sums: list[FloatArray] = []
    dmu: list[FloatArray] = []
    dead = np.zeros((k, n), dtype=bool)
    for params, x in zip(premise, X.T, strict=True):
        x = np.ascontiguousarray(x)
        mu, grad = _memberships(family, params, x, with_grad)
        if grad is not None:
            dmu.append(grad)
        total = mu.sum(axis=1)
        underflow = ~(total > _UNDERFLOW)
        total[underflow] = 1.0
        mu /= total[:, None, :]
        if underflow.any():
            log_mu = family.log(x, params[:, :, None, :]).transpose(0, 2, 1)[underflow]
            log_mu -= log_mu.max(axis=-1, keepdims=True)
            soft = np.exp(log_mu)
            mu.transpose(0, 2, 1)[underflow] = soft / soft.sum(axis=-1, keepdims=True)
            dead |= underflow
        nus.append(mu)
        sums.append(total)
    R = int(np.prod([nu.shape[1] for nu in nus]))
    normalized = _outer(nus, out=_buffer(scratch, "normalized", (k, R, n)))
    return Firing(normalized, nus, sums, dead, dmu)


def _log_domain_weights(
    family: MembershipFamily,
    premise: list[FloatArray],
    rules: IntArray,
    X: FloatArray,
    dead: NDArray[np.bool_],
) -> FloatArray:
    """Normalised weights of the ``dead`` (output, sample) pairs, (n_dead, R), by a softmax."""
    output_index, sample_index = np.nonzero(dead)
    log_w = np.zeros((output_index.size, rules.shape[0]))
    for j, params in enumerate(premise):
        x = X[sample_index, j][:, None]
        log_mu = family.log(x, params[output_index])
        # Shift each input's logs to a maximum of 0 before summing: a far input's logs can be
        # -1e12, which would swamp the others' digits.
        log_mu -= log_mu.max(axis=-1, keepdims=True)
        log_w += log_mu[:, rules[:, j]]
    log_w -= log_w.max(axis=-1, keepdims=True)
    w = np.exp(log_w)
    return np.asarray(w / w.sum(axis=-1, keepdims=True))


def rule_outputs(
    consequents: FloatArray, X: FloatArray, scratch: Scratch | None = None
) -> FloatArray:
    """Linear rule outputs f_r(x), (k, R, n), from (k, R, d + 1) consequents and (n, d) inputs."""
    d = X.shape[1]
    f = _buffer(scratch, "rule_out", (*consequents.shape[:2], X.shape[0]))
    np.matmul(consequents[:, :, :d], X.T, out=f)
    f += consequents[:, :, d, None]
    return f


def weighted_sum(normalized: FloatArray, rule_out: FloatArray) -> FloatArray:
    """System outputs (k, n) from normalised weights and rule outputs, both (k, R, n)."""
    return np.asarray(np.einsum("krn,krn->kn", normalized, rule_out))


def evaluate(
    family: MembershipFamily,
    premise: list[FloatArray],
    rules: IntArray,
    consequents: FloatArray,
    X: FloatArray,
    *,
    chunk: int = 8192,
) -> FloatArray:
    """System outputs, (k, n), evaluated in chunks of ``chunk`` samples to stay in cache.

    The weighted sum is one batched matrix product: ``[consequents | 1]^T @ w`` gives the
    numerator (contracted with [x, 1] afterwards) and, in its last row, the total firing strength.
    """
    k = consequents.shape[0]
    n, d = X.shape
    extended = np.concatenate([consequents, np.ones((k, consequents.shape[1], 1))], axis=-1)
    extended_t = np.ascontiguousarray(extended.transpose(0, 2, 1))
    out = np.empty((k, n))
    XT = np.ascontiguousarray(X.T)
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        weights: FloatArray | None = None
        for j, params in enumerate(premise):
            mu = family.evaluate(XT[j, start:stop], params[:, :, None, :])
            g = mu[:, rules[:, j], :]
            weights = g if weights is None else np.multiply(weights, g, out=weights)
        assert weights is not None
        sums = np.matmul(extended_t, weights)
        total = sums[:, d + 1]
        numerator = (sums[:, :d] * XT[None, :, start:stop]).sum(axis=1) + sums[:, d]
        dead = ~(total > _UNDERFLOW)
        with np.errstate(divide="ignore", invalid="ignore"):
            block = numerator / total
        if dead.any():
            Xc = X[start:stop]
            wn = _log_domain_weights(family, premise, rules, Xc, dead)
            rows, cols = np.nonzero(dead)
            f = np.einsum("md,mrd->mr", Xc[cols], consequents[rows, :, :d])
            f += consequents[rows, :, d]
            block[dead] = (wn * f).sum(axis=-1)
        out[:, start:stop] = block
    return out


def output_jacobian(firing: Firing, rule_out: FloatArray, y_hat: FloatArray) -> list[FloatArray]:
    """Derivatives of each output in each premise parameter, per sample.

    With nu_j = mu_j / S_j (S_j = sum_m mu_j[m]) and y = sum_r f_r prod_j nu_j[r_j],
    d y / d mu_j[m] = (C_j[m] - y) / S_j, where C_j[m] sums f_r prod_{i != j} nu_i over the rules
    using function m of input j. No membership is ever divided by.

    Parameters
    ----------
    firing : from :func:`fire` with ``with_grad=True``.
    rule_out : (k, R, n) rule outputs f_r.
    y_hat : (k, n) system outputs.

    Returns
    -------
    list of d (n_params, k, M_j, n) arrays, d y_hat / d premise[j][..., p].
    """
    k, _, n = rule_out.shape
    grid = rule_out.reshape(k, *[nu.shape[1] for nu in firing.nu], n)
    jac: list[FloatArray] = []
    for c, total, grad in zip(
        _grid_contractions(grid, firing.nu), firing.sums, firing.dmu, strict=True
    ):
        c -= y_hat[:, None, :]
        c *= np.where(firing.dead, 0.0, 1.0 / total)[:, None, :]
        jac.append(c[None] * grad)
    return jac


def _grid_contractions(grid: FloatArray, factors: list[FloatArray]) -> list[FloatArray]:
    """For each j, sum over the other grid axes of ``grid * prod_{i != j} factor_i``, (k, M_j, n).

    Peels off the last input: its result contracts with the outer product of the others, and
    the rest recurse on the grid contracted with the last input's factor. Two passes over the
    full grid, whatever d.
    """
    if len(factors) == 1:
        return [np.array(grid)]
    k, n = grid.shape[0], grid.shape[-1]
    last = factors[-1]
    flat = grid.reshape(k, -1, last.shape[1], n)
    d_last = np.einsum("kgcn,kgn->kcn", flat, _outer(factors[:-1]))
    reduced = np.einsum("kgcn,kcn->kgn", flat, last).reshape(*grid.shape[:-2], n)
    return [*_grid_contractions(reduced, factors[:-1]), d_last]


def flatten(premise: list[FloatArray]) -> FloatArray:
    """Premise parameters as one (k, P) array."""
    return np.concatenate([p.reshape(p.shape[0], -1) for p in premise], axis=1)


def unflatten(flat: FloatArray, like: list[FloatArray]) -> list[FloatArray]:
    """Inverse of :func:`flatten`, shaped like ``like``."""
    out: list[FloatArray] = []
    start = 0
    for p in like:
        size = p[0].size
        out.append(flat[:, start : start + size].reshape(p.shape).copy())
        start += size
    return out


def grid_rules(n_mfs: list[int]) -> IntArray:
    """All combinations of membership functions, the last input varying fastest (MATLAB's order).

    Returns
    -------
    rules : (prod(n_mfs), d) int array
    """
    grids = np.meshgrid(*[np.arange(m) for m in n_mfs], indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1).astype(np.int64)
