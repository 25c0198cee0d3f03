"""Membership functions of the ANFIS premise layer, with analytic derivatives.

The three families equal scikit-fuzzy's ``gaussmf``, ``gbellmf`` and ``gauss2mf`` (and MATLAB's
functions of the same names). Parameters are kept in scikit-fuzzy's order:

=========  ==========================  =====================================
family     parameters (last axis)      MATLAB ``.fis`` order
=========  ==========================  =====================================
gauss      (mean, sigma)               ``gaussmf [sigma mean]``
gbell      (a, b, c)                   ``gbellmf [a b c]``
gauss2     (mean1, sigma1, mean2,      ``gauss2mf [sigma1 mean1 sigma2 mean2]``
           sigma2)
=========  ==========================  =====================================

All functions broadcast ``x`` against the parameter arrays elementwise. ``gauss2`` is defined as
MATLAB defines it, the product of a left half-Gaussian (1 right of ``mean1``) and a right
half-Gaussian (1 left of ``mean2``), so it stays defined if training moves ``mean1`` past ``mean2``;
for ``mean1 <= mean2`` it is scikit-fuzzy's function.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cdpr.types import FloatArray


def gaussmf(x: ArrayLike, mean: ArrayLike, sigma: ArrayLike) -> FloatArray:
    """Gaussian membership ``exp(-(x - mean)^2 / (2 sigma^2))``, broadcasting."""
    with np.errstate(over="ignore", under="ignore"):
        diff = np.asarray(x, dtype=float) - np.asarray(mean, dtype=float)
        # scikit-fuzzy's expression, so that the two agree to the last bit.
        return np.asarray(np.exp(-(diff**2.0) / (2.0 * np.asarray(sigma, dtype=float) ** 2.0)))


# Standardised distances are clipped here: beyond it every membership is 0 (or its log finite
# and hugely negative), and absurd inputs such as 1e300 then give 0 instead of inf * 0 = NaN.
_Z_LIMIT = 1e150


def _standardised(x: FloatArray, mean: FloatArray, sigma: FloatArray) -> FloatArray:
    with np.errstate(over="ignore", invalid="ignore"):
        z = np.subtract(x, mean)
        z /= sigma
    return np.clip(z, -_Z_LIMIT, _Z_LIMIT, out=z)


def gbellmf(x: ArrayLike, a: ArrayLike, b: ArrayLike, c: ArrayLike) -> FloatArray:
    """Generalised bell ``1 / (1 + |(x - c) / a|^(2 b))``, broadcasting."""
    with np.errstate(over="ignore", under="ignore"):
        diff = np.asarray(x, dtype=float) - np.asarray(c, dtype=float)
        power = np.abs(diff / np.asarray(a, dtype=float)) ** (2.0 * np.asarray(b, dtype=float))
        return np.asarray(1.0 / (1.0 + power))


def gauss2mf(
    x: ArrayLike, mean1: ArrayLike, sigma1: ArrayLike, mean2: ArrayLike, sigma2: ArrayLike
) -> FloatArray:
    """Two-sided Gaussian: left flank ``mean1, sigma1``, right flank ``mean2, sigma2``."""
    x = np.asarray(x, dtype=float)
    left = np.where(x < mean1, gaussmf(x, mean1, sigma1), 1.0)
    right = np.where(x > mean2, gaussmf(x, mean2, sigma2), 1.0)
    return np.asarray(left * right)


def _gauss_grad(
    x: FloatArray, mean: FloatArray, sigma: FloatArray
) -> tuple[FloatArray, FloatArray]:
    # In place where possible: these run on every epoch's full sample set.
    z = _standardised(x, mean, sigma)
    mu = np.square(z)
    mu *= -0.5
    np.exp(mu, out=mu)
    grad = np.empty((2, *mu.shape))
    np.multiply(mu, z, out=grad[0])
    grad[0] /= sigma  # d/d mean = mu (x - mean) / sigma^2
    np.multiply(grad[0], z, out=grad[1])  # d/d sigma = mu (x - mean)^2 / sigma^3
    return mu, grad


def _gauss_grad_packed(x: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
    return _gauss_grad(x, p[..., 0], p[..., 1])


def _gbell_grad(x: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
    a, b, c = p[..., 0], p[..., 1], p[..., 2]
    diff = x - c
    with np.errstate(over="ignore", under="ignore", divide="ignore"):
        ratio = np.minimum(np.abs(diff / a), 1e300)
        mu = 1.0 / (1.0 + ratio ** (2.0 * b))
        # mu (1 - mu) = r^(2b) / (1 + r^(2b))^2, the common factor of all three partials;
        # the derivative in c and b has a removable singularity at x = c (limit 0 for b > 1/2).
        shoulder = mu * (1.0 - mu)
        at_centre = diff == 0.0
        safe_diff = np.where(at_centre, 1.0, diff)
        safe_ratio = np.where(at_centre, 1.0, ratio)
        d_a = 2.0 * b / a * shoulder
        d_b = np.where(at_centre, 0.0, -2.0 * np.log(safe_ratio) * shoulder)
        d_c = np.where(at_centre, 0.0, 2.0 * b / safe_diff * shoulder)
    return mu, np.stack([d_a, d_b, d_c])


def _gauss2_grad(x: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
    on_left = x < p[..., 0]
    on_right = x > p[..., 2]
    left, d_left = _gauss_grad(x, p[..., 0], p[..., 1])
    right, d_right = _gauss_grad(x, p[..., 2], p[..., 3])
    left = np.where(on_left, left, 1.0)
    right = np.where(on_right, right, 1.0)
    d_left = np.where(on_left, d_left, 0.0) * right
    d_right = np.where(on_right, d_right, 0.0) * left
    return left * right, np.concatenate([d_left, d_right])


def _gauss_eval(x: FloatArray, p: FloatArray) -> FloatArray:
    return gaussmf(x, p[..., 0], p[..., 1])


def _gbell_eval(x: FloatArray, p: FloatArray) -> FloatArray:
    return gbellmf(x, p[..., 0], p[..., 1], p[..., 2])


def _gauss2_eval(x: FloatArray, p: FloatArray) -> FloatArray:
    return gauss2mf(x, p[..., 0], p[..., 1], p[..., 2], p[..., 3])


def _gauss_log(x: FloatArray, p: FloatArray) -> FloatArray:
    return np.asarray(-0.5 * _standardised(x, p[..., 0], p[..., 1]) ** 2)


def _gbell_log(x: FloatArray, p: FloatArray) -> FloatArray:
    with np.errstate(over="ignore", divide="ignore", under="ignore"):
        log_ratio = np.log(np.abs(x - p[..., 2])) - np.log(np.abs(p[..., 0]))
        # log(1 + r^(2b)) without overflow: softplus of 2 b log r.
        return np.asarray(-np.logaddexp(0.0, 2.0 * p[..., 1] * log_ratio))


def _gauss2_log(x: FloatArray, p: FloatArray) -> FloatArray:
    left = np.where(x < p[..., 0], -0.5 * _standardised(x, p[..., 0], p[..., 1]) ** 2, 0.0)
    right = np.where(x > p[..., 2], -0.5 * _standardised(x, p[..., 2], p[..., 3]) ** 2, 0.0)
    return np.asarray(left + right)


@dataclass(frozen=True)
class MembershipFamily:
    """One parametric family: its parameter names and vectorised kernels.

    ``evaluate(x, p)``, ``log(x, p)`` and ``gradient(x, p)`` take ``x`` of any shape and ``p`` of
    shape ``x.shape + (n_params,)`` (or broadcastable to it); ``gradient`` returns the membership
    and its partial derivatives stacked on a *leading* axis, shape ``(n_params, ...)``.
    """

    name: str
    matlab_name: str
    parameter_names: tuple[str, ...]
    width_indices: tuple[int, ...]
    matlab_order: tuple[int, ...]

    @property
    def n_params(self) -> int:
        """Number of parameters of one membership function."""
        return len(self.parameter_names)

    def evaluate(self, x: FloatArray, p: FloatArray) -> FloatArray:
        """Membership values, shape ``broadcast(x, p[..., 0])``."""
        return _EVAL[self.name](x, p)

    def log(self, x: FloatArray, p: FloatArray) -> FloatArray:
        """Natural log of the membership, finite where the membership underflows to 0."""
        return _LOG[self.name](x, p)

    def gradient(self, x: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Membership values and their partial derivatives in the parameters (leading axis)."""
        return _GRAD[self.name](x, p)


_EVAL = {"gauss": _gauss_eval, "gbell": _gbell_eval, "gauss2": _gauss2_eval}
_LOG = {"gauss": _gauss_log, "gbell": _gbell_log, "gauss2": _gauss2_log}
_GRAD = {"gauss": _gauss_grad_packed, "gbell": _gbell_grad, "gauss2": _gauss2_grad}

FAMILIES: dict[str, MembershipFamily] = {
    "gauss": MembershipFamily("gauss", "gaussmf", ("mean", "sigma"), (1,), (1, 0)),
    "gbell": MembershipFamily("gbell", "gbellmf", ("a", "b", "c"), (0,), (0, 1, 2)),
    "gauss2": MembershipFamily(
        "gauss2", "gauss2mf", ("mean1", "sigma1", "mean2", "sigma2"), (1, 3), (1, 0, 3, 2)
    ),
}
MF_TYPES = tuple(FAMILIES)


def get_family(mf_type: str) -> MembershipFamily:
    """The family called ``mf_type``; ValueError naming the choices otherwise."""
    try:
        return FAMILIES[mf_type]
    except KeyError:
        raise ValueError(f"`mf_type` must be one of {list(MF_TYPES)}, got {mf_type!r}") from None


def grid_parameters(mf_type: str, low: float, high: float, n_mfs: int) -> FloatArray:
    """Evenly spaced membership functions over ``[low, high]``, as MATLAB's grid partition.

    Neighbouring functions cross at membership 0.5, half-way between their centres.

    Returns
    -------
    params : (n_mfs, n_params) array
    """
    centres = np.linspace(low, high, n_mfs)
    half_spacing = (high - low) / (2.0 * (n_mfs - 1))
    return centred_parameters(mf_type, centres, np.full(n_mfs, half_spacing))


def centred_parameters(mf_type: str, centres: FloatArray, half_widths: FloatArray) -> FloatArray:
    """Functions centred at ``centres`` whose membership is 0.5 at ``centre ± half_width``.

    Returns
    -------
    params : (len(centres), n_params) array
    """
    centres = np.asarray(centres, dtype=float)
    half_widths = np.asarray(half_widths, dtype=float)
    to_sigma = 1.0 / np.sqrt(2.0 * np.log(2.0))
    if mf_type == "gauss":
        return np.stack([centres, half_widths * to_sigma], axis=-1)
    if mf_type == "gbell":
        return np.stack([half_widths, np.full_like(centres, 2.0), centres], axis=-1)
    if mf_type == "gauss2":
        # A flat top over the central quarter of the half-width, flanks reaching 0.5 at the edge.
        plateau = 0.25 * half_widths
        sigma = (half_widths - plateau) * to_sigma
        return np.stack([centres - plateau, sigma, centres + plateau, sigma], axis=-1)
    raise ValueError(f"`mf_type` must be one of {list(MF_TYPES)}, got {mf_type!r}")
