"""Membership functions: equal to scikit-fuzzy's, analytic derivatives equal finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import skfuzzy
from hypothesis import given, settings
from hypothesis import strategies as st

from cdpr.anfis.membership import (
    FAMILIES,
    centred_parameters,
    gauss2mf,
    gaussmf,
    gbellmf,
    get_family,
    grid_parameters,
)

X = np.linspace(-6.0, 6.0, 241)
finite = st.floats(-5.0, 5.0, allow_nan=False)
width = st.floats(0.05, 5.0)


@settings(max_examples=60, deadline=None)
@given(mean=finite, sigma=width)
def test_gaussmf_equals_skfuzzy(mean: float, sigma: float) -> None:
    np.testing.assert_allclose(
        gaussmf(X, mean, sigma), skfuzzy.gaussmf(X, mean, sigma), rtol=1e-14, atol=0
    )


@settings(max_examples=60, deadline=None)
@given(a=width, b=st.floats(0.2, 6.0), c=finite)
def test_gbellmf_equals_skfuzzy(a: float, b: float, c: float) -> None:
    np.testing.assert_allclose(gbellmf(X, a, b, c), skfuzzy.gbellmf(X, a, b, c), rtol=1e-14, atol=0)


@settings(max_examples=60, deadline=None)
@given(m1=finite, s1=width, gap=st.floats(0.0, 3.0), s2=width)
def test_gauss2mf_equals_skfuzzy(m1: float, s1: float, gap: float, s2: float) -> None:
    m2 = m1 + gap
    np.testing.assert_allclose(
        gauss2mf(X, m1, s1, m2, s2), skfuzzy.gauss2mf(X, m1, s1, m2, s2), rtol=1e-14, atol=0
    )


def test_gauss2mf_with_crossed_means_is_the_product_of_its_flanks() -> None:
    # MATLAB's definition; scikit-fuzzy refuses mean1 > mean2. Between the means both flanks act.
    x = np.array([0.0, 1.0, 2.0])
    got = gauss2mf(x, 2.0, 1.0, 0.0, 1.0)
    expected = np.exp(-0.5 * (x - 2.0) ** 2) * np.exp(-0.5 * x**2)
    expected[0] = np.exp(-2.0)  # x = 0: left flank only (x > mean2 is false)
    expected[2] = np.exp(-2.0)  # x = 2: right flank only
    np.testing.assert_allclose(got, expected, rtol=1e-14, atol=0)


PARAMS = {
    "gauss": np.array([0.3, 1.2]),
    "gbell": np.array([1.1, 1.7, -0.4]),
    "gauss2": np.array([-0.5, 0.7, 0.9, 1.3]),
}


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_analytic_derivatives_match_central_differences(name: str) -> None:
    family = get_family(name)
    p = PARAMS[name]
    x = np.linspace(-4.0, 4.0, 161) + 1e-3  # avoid sitting exactly on a gauss2 kink
    mu, grad = family.gradient(x, p)
    np.testing.assert_allclose(mu, family.evaluate(x, p), rtol=1e-13, atol=1e-300)
    assert grad.shape == (family.n_params, x.size)
    for i in range(family.n_params):
        h = 1e-6
        up, down = p.copy(), p.copy()
        up[i] += h
        down[i] -= h
        numeric = (family.evaluate(x, up) - family.evaluate(x, down)) / (2 * h)
        np.testing.assert_allclose(grad[i], numeric, rtol=0, atol=1e-8)


def test_gbell_derivatives_at_the_centre_are_finite_limits() -> None:
    family = get_family("gbell")
    for b in (0.3, 1.0, 2.0):
        mu, grad = family.gradient(np.array([1.5]), np.array([0.8, b, 1.5]))
        assert mu[0] == 1.0
        assert np.all(np.isfinite(grad))
        np.testing.assert_array_equal(grad[:, 0], [0.0, 0.0, 0.0])


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_log_membership_is_finite_where_the_membership_underflows(name: str) -> None:
    family = get_family(name)
    p = PARAMS[name]
    x = np.array([-1.0, 0.2, 2.0, 1e3, -1e4])
    log_mu = family.log(x, p)
    assert np.all(np.isfinite(log_mu))
    near = np.abs(x) < 10
    np.testing.assert_allclose(
        np.exp(log_mu[near]), family.evaluate(x[near], p), rtol=1e-12, atol=0
    )


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_grid_parameters_cross_at_one_half_between_centres(name: str) -> None:
    family = get_family(name)
    params = grid_parameters(name, -2.0, 4.0, 4)
    centres = np.linspace(-2.0, 4.0, 4)
    midpoints = 0.5 * (centres[1:] + centres[:-1])
    for m in range(3):
        left = family.evaluate(midpoints[m : m + 1], params[m])
        right = family.evaluate(midpoints[m : m + 1], params[m + 1])
        np.testing.assert_allclose([left[0], right[0]], [0.5, 0.5], rtol=1e-12, atol=0)
    np.testing.assert_allclose(
        family.evaluate(centres, params[np.arange(4)]), 1.0, rtol=1e-12, atol=0
    )


def test_centred_parameters_and_unknown_family() -> None:
    params = centred_parameters("gbell", np.array([0.0, 1.0]), np.array([0.5, 0.25]))
    np.testing.assert_allclose(params, [[0.5, 2.0, 0.0], [0.25, 2.0, 1.0]], rtol=0, atol=0)
    with pytest.raises(ValueError, match=r"`mf_type` must be one of \['gauss', 'gbell', "):
        get_family("triangle")
