"""The batched kernels: system gradients against finite differences, grid and general paths,
and the underflow guard (no NaN where every rule stops firing)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cdpr.anfis import engine, training
from cdpr.anfis.membership import FAMILIES, get_family


def _system(name: str, n_mfs: list[int], k: int = 2, n: int = 40, seed: int = 0):
    rng = np.random.default_rng(seed)
    family = get_family(name)
    X = rng.random((n, len(n_mfs)))
    premise = training.initial_premise(family, X, n_mfs, k, init="grid", seed=None)
    premise = [p * (1.0 + 0.1 * rng.standard_normal(p.shape)) for p in premise]
    training.clip_widths(family, premise, np.ones(len(n_mfs)))
    consequents = rng.standard_normal((k, int(np.prod(n_mfs)), len(n_mfs) + 1))
    return family, X, premise, consequents


def _outputs(family, premise, consequents, X):
    firing = engine.fire(family, premise, X)
    return engine.weighted_sum(firing.normalized, engine.rule_outputs(consequents, X))


@pytest.mark.parametrize("name", sorted(FAMILIES))
@pytest.mark.parametrize("n_mfs", [[2, 3], [3, 2, 2], [2, 2, 2, 2]])
def test_output_jacobian_matches_central_differences(name: str, n_mfs: list[int]) -> None:
    family, X, premise, consequents = _system(name, n_mfs)
    firing = engine.fire(family, premise, X, with_grad=True)
    rule_out = engine.rule_outputs(consequents, X)
    jac = engine.output_jacobian(firing, rule_out, engine.weighted_sum(firing.normalized, rule_out))
    for j, params in enumerate(premise):
        for index in np.ndindex(params.shape):
            output, m, q = index
            h = 1e-6 * max(1.0, abs(params[index]))
            up = [p.copy() for p in premise]
            down = [p.copy() for p in premise]
            up[j][index] += h
            down[j][index] -= h
            numeric = _outputs(family, up, consequents, X) - _outputs(family, down, consequents, X)
            numeric /= 2 * h
            expected = np.zeros_like(numeric)
            expected[output] = jac[j][q, output, m]
            np.testing.assert_allclose(numeric, expected, rtol=0, atol=2e-8)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_grid_firing_equals_general_rule_evaluation(name: str) -> None:
    family, X, premise, consequents = _system(name, [3, 2, 4], k=3)
    rules = engine.grid_rules([3, 2, 4])
    expected = _outputs(family, premise, consequents, X)
    np.testing.assert_allclose(
        engine.evaluate(family, premise, rules, consequents, X), expected, rtol=1e-13, atol=1e-14
    )
    # and chunking does not change anything
    np.testing.assert_allclose(
        engine.evaluate(family, premise, rules, consequents, X, chunk=7),
        expected,
        rtol=1e-13,
        atol=1e-14,
    )


def test_grid_rules_enumerate_the_last_input_fastest() -> None:
    np.testing.assert_array_equal(
        engine.grid_rules([2, 3]), [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]]
    )


def test_far_away_points_give_the_nearest_rules_output_not_nan() -> None:
    family, _X, premise, consequents = _system("gauss", [2, 2], k=1)
    far = np.array([[1e6, 0.5], [-1e6, -1e6], [0.5, 0.5]])
    rules = engine.grid_rules([2, 2])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = engine.evaluate(family, premise, rules, consequents, far)
        firing = engine.fire(family, premise, far, with_grad=True)
    assert np.all(np.isfinite(out))
    assert firing.dead[0].tolist() == [True, True, False]
    np.testing.assert_allclose(firing.normalized.sum(axis=1), 1.0, rtol=1e-14, atol=0)
    # x -> +inf along input 0: the rules on input 0's largest log-membership take over.
    mean, sigma = premise[0][0, :, 0], premise[0][0, :, 1]
    winner = int(np.argmax(-((1e6 - mean) ** 2) / (2 * sigma**2)))
    weights = firing.normalized[0, :, 0].reshape(2, 2)
    np.testing.assert_allclose(weights[winner].sum(), 1.0, rtol=1e-14, atol=0)
    # the general (gather) path and the grid path agree on the far points too
    grid_out = engine.weighted_sum(firing.normalized, engine.rule_outputs(consequents, far))
    np.testing.assert_allclose(out, grid_out, rtol=1e-12, atol=1e-12)
    jac = engine.output_jacobian(firing, engine.rule_outputs(consequents, far), grid_out)
    assert all(np.all(np.isfinite(j)) for j in jac)


def test_flatten_round_trip() -> None:
    _, _, premise, _ = _system("gbell", [2, 3, 2], k=3)
    flat = engine.flatten(premise)
    assert flat.shape == (3, (2 + 3 + 2) * 3)
    for a, b in zip(engine.unflatten(flat, premise), premise, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_predictions_far_outside_the_training_range_are_finite(name: str) -> None:
    family, _, premise, consequents = _system(name, [3, 2], k=2)
    rules = engine.grid_rules([3, 2])
    far = np.array([[1e8, 0.5], [-1e300, 1e300], [0.5, -1e12], [0.3, 0.7]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = engine.evaluate(family, premise, rules, consequents, far)
        firing = engine.fire(family, premise, far, with_grad=True)
    assert np.all(np.isfinite(out[:, [0, 2, 3]]))
    assert np.all(np.isfinite(firing.normalized))
    np.testing.assert_allclose(firing.normalized.sum(axis=1), 1.0, rtol=1e-12, atol=0)
