"""The Irvine catenary against fsolve on the two equations of docs/physics.md, and its limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, note, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from cdpr import catenary
from tests.cdpr import reference as ref

LENGTH_ATOL_INEXTENSIBLE = 1e-9  # m (issue 2)
LENGTH_ATOL_ELASTIC = 1e-8  # m (issue 2)
FORCE_ATOL = 1e-6  # N (issue 2)
# fsolve + Newton polish reaches ~1e-13 relative in V; forces of 1e4 N need a relative part
FORCE_RTOL = 1e-11

SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _log_uniform(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(math.log10(low), math.log10(high)).map(lambda e: 10.0**e)


@st.composite
def spans(draw: st.DrawFn, *, elastic: bool | None = None) -> dict[str, float]:
    """One cable: horizontal force, span, weight and compliance, sag from taut to slack."""
    d = draw(st.floats(0.05, 20.0))
    h = draw(st.floats(-10.0, 20.0))
    w = draw(_log_uniform(0.01, 20.0))
    ratio = draw(_log_uniform(1e-4, 6.0))  # w d / H: 1e-4 is taut, 6 is very slack
    horizontal = w * d / ratio
    is_elastic = draw(st.booleans()) if elastic is None else elastic
    inv_ea = 0.0
    if is_elastic:
        strain = draw(_log_uniform(1e-7, 0.05))
        chord = math.hypot(d, h)
        tension_scale = horizontal * chord / d + w * chord
        inv_ea = strain / tension_scale
    case = {"H": horizontal, "d": d, "h": h, "w": w, "inv_ea": inv_ea}
    note(f"span = {case!r}")  # this hypothesis prints empty argument values: say them here
    return case


def length_atol(inv_ea: float) -> float:
    return LENGTH_ATOL_ELASTIC if inv_ea > 0 else LENGTH_ATOL_INEXTENSIBLE


def vec(*values: float) -> list[np.ndarray]:
    """Each value as a 1-element array (scalars are checked on their own)."""
    return [np.array([value], dtype=float) for value in values]


def batch(cases: list[dict[str, float]]) -> dict[str, np.ndarray]:
    return {key: np.array([case[key] for case in cases]) for key in cases[0]}


# -- given H -----------------------------------------------------------------------------------
@SETTINGS
@given(st.lists(spans(), min_size=1, max_size=8))
def test_given_horizontal_matches_fsolve(cases: list[dict[str, float]]) -> None:
    b = batch(cases)
    result = catenary.solve_given_horizontal(b["H"], b["d"], b["h"], b["w"], b["inv_ea"])
    assert result.cable_length.shape == (len(cases),)
    assert np.all(result.converged)
    for k, case in enumerate(cases):
        vertical, length, vertical_error, length_error = ref.catenary_from_horizontal_with_error(
            case["H"], case["d"], case["h"], case["w"], case["inv_ea"]
        )
        # L0 to 1e-9 / 1e-8 m, plus the reference's own (conservative) bound, which reaches
        # ~1e-10 m only for the tautest cables here (H / w = 1e4 m and more)
        assert_allclose(
            result.cable_length[k],
            length,
            rtol=0,
            atol=length_atol(case["inv_ea"]) + length_error,
            err_msg=f"L0 for {case}",
        )
        # V to 1e-6 N, plus what fsolve itself can guarantee: for a taut, nearly vertical cable
        # the Irvine equations barely depend on V (e.g. H = 625 N, d = 0.0625, h = 4: 1e-4 N)
        assert_allclose(
            result.vertical_force[k],
            vertical,
            rtol=FORCE_RTOL,
            atol=FORCE_ATOL + vertical_error,
            err_msg=f"V for {case}",
        )


@SETTINGS
@given(spans(elastic=False))
def test_inextensible_matches_the_textbook_closed_form(case: dict[str, float]) -> None:
    # L0^2 = h^2 + (2 a sinh(d / 2a))^2 with a = H / w (a second, formula-level reference)
    a = case["H"] / case["w"]
    expected = math.hypot(case["h"], 2 * a * math.sinh(case["d"] / (2 * a)))
    result = catenary.solve_given_horizontal(*vec(case["H"], case["d"], case["h"], case["w"], 0.0))
    assert_allclose(result.cable_length[0], expected, rtol=1e-13, atol=LENGTH_ATOL_INEXTENSIBLE)


def test_given_horizontal_broadcasts() -> None:
    H = np.array([[300.0], [900.0]])  # (2, 1)
    d = np.array([2.0, 4.0, 6.0])  # (3,)
    result = catenary.solve_given_horizontal(H, d, 1.5, 2.35, 0.0)
    assert result.cable_length.shape == (2, 3)
    assert result.vertical_force.shape == (2, 3)
    assert result.converged.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            single = catenary.solve_given_horizontal(H[i, 0], d[j], 1.5, 2.35, 0.0)
            assert_allclose(result.cable_length[i, j], single.cable_length, rtol=1e-15, atol=0)


@pytest.mark.parametrize("inv_ea", [0.0, 4e-7])
def test_scalar_arguments_give_scalar_results(inv_ea: float) -> None:
    # "elementwise, broadcasting" includes plain floats (0-d arrays)
    from_h = catenary.solve_given_horizontal(500.0, 3.0, 2.0, 2.35, inv_ea)
    assert np.shape(from_h.cable_length) == ()
    assert bool(from_h.converged)
    vector = catenary.solve_given_horizontal(*vec(500.0, 3.0, 2.0, 2.35, inv_ea))
    assert_allclose(from_h.cable_length, vector.cable_length[0], rtol=1e-15, atol=0)
    from_l = catenary.solve_given_length(float(from_h.cable_length), 3.0, 2.0, 2.35, inv_ea)
    assert np.shape(from_l.horizontal_tension) == ()
    V, L0 = float(from_h.vertical_force), float(from_h.cable_length)
    assert np.shape(catenary.max_deflection(500.0, V, L0, 3.0, 2.0, 2.35, inv_ea)) == ()
    x, z = catenary.profile(500.0, V, L0, 2.35, inv_ea, 5)
    assert x.shape == z.shape == (5,)
    smallest, largest = catenary.tension_extremes(500.0, V, L0, 2.35)
    assert np.shape(smallest) == np.shape(largest) == ()


# -- given L0 ----------------------------------------------------------------------------------
@SETTINGS
@given(st.lists(spans(), min_size=1, max_size=6))
def test_given_length_inverts_given_horizontal(cases: list[dict[str, float]]) -> None:
    b = batch(cases)
    forward = catenary.solve_given_horizontal(b["H"], b["d"], b["h"], b["w"], b["inv_ea"])
    back = catenary.solve_given_length(forward.cable_length, b["d"], b["h"], b["w"], b["inv_ea"])
    assert np.all(back.converged), cases
    for k, case in enumerate(cases):
        # backward error: the H found must reproduce the length (well posed however taut)
        _v, length = ref.catenary_from_horizontal(
            float(back.horizontal_tension[k]), case["d"], case["h"], case["w"], case["inv_ea"]
        )
        assert_allclose(
            length,
            forward.cable_length[k],
            rtol=0,
            atol=length_atol(case["inv_ea"]),
            err_msg=f"{case}",
        )
        # forward error: how well L0 determines H depends on the conditioning (a taut cable's
        # length barely depends on H); the tolerance is 1e-6 N plus the reference's own bound
        # (attainable residual through the inverse Jacobian of the (H, V) problem)
        try:
            _h, _v, h_error, v_error = ref.catenary_from_length_with_error(
                float(forward.cable_length[k]), case["d"], case["h"], case["w"], case["inv_ea"]
            )
        except (ValueError, RuntimeError):
            # L0 rounds to the chord (H is not determined by L0 at all), or a taut, nearly
            # vertical cable where fsolve cannot find (H, V) from L0: backward error only
            continue
        if not (math.isfinite(h_error) and math.isfinite(v_error)):
            continue  # singular Jacobian: H is not determined by L0
        assert_allclose(
            back.horizontal_tension[k],
            case["H"],
            rtol=1e-10,
            atol=FORCE_ATOL + h_error,
            err_msg=f"H round trip for {case}",
        )
        assert_allclose(
            back.vertical_force[k],
            forward.vertical_force[k],
            rtol=1e-10,
            atol=FORCE_ATOL + v_error,
            err_msg=f"V round trip for {case}",
        )


@SETTINGS
@given(
    st.floats(0.2, 20.0),
    st.floats(-10.0, 15.0),
    _log_uniform(0.01, 20.0),
    _log_uniform(1e-4, 0.6),
    st.sampled_from([0.0, 1e-7, 4e-6]),
)
def test_given_length_matches_fsolve_for_slack_cables(
    d: float, h: float, w: float, slack: float, inv_ea: float
) -> None:
    note(f"d={d!r} h={h!r} w={w!r} slack={slack!r} inv_ea={inv_ea!r}")
    length = math.hypot(d, h) * (1.0 + slack)
    result = catenary.solve_given_length(*vec(length, d, h, w, inv_ea))
    assert bool(result.converged[0])
    horizontal, vertical, h_error, v_error = ref.catenary_from_length_with_error(
        length, d, h, w, inv_ea
    )
    # 1e-6 N plus the reference's own error bound; slack cables are well conditioned
    assert_allclose(result.horizontal_tension[0], horizontal, rtol=1e-10, atol=FORCE_ATOL + h_error)
    assert_allclose(result.vertical_force[0], vertical, rtol=1e-10, atol=FORCE_ATOL + v_error)


def test_given_length_reports_what_cannot_hang() -> None:
    # an inextensible cable shorter than its chord cannot span it: a status, not an exception
    result = catenary.solve_given_length(np.array([4.0, 5.5]), 3.0, 4.0, 2.35, 0.0)
    assert result.converged.tolist() == [False, True]
    assert np.isnan(result.horizontal_tension[0]) or not result.converged[0]
    # an elastic one can, stretched
    stretched = catenary.solve_given_length(*vec(4.999, 3.0, 4.0, 2.35, 1e-6))
    assert bool(stretched.converged[0])
    _v, length = ref.catenary_from_horizontal(
        float(stretched.horizontal_tension[0]), 3.0, 4.0, 2.35, 1e-6
    )
    assert_allclose(length, 4.999, rtol=0, atol=LENGTH_ATOL_ELASTIC)


# -- tensions ----------------------------------------------------------------------------------
@SETTINGS
@given(spans(), st.floats(-1.0, 1.0))
def test_tensions_along_the_cable(case: dict[str, float], where: float) -> None:
    H, w = case["H"], case["w"]
    vertical, length = ref.catenary_from_horizontal(H, case["d"], case["h"], w, case["inv_ea"])
    # also a V that puts the lowest point inside the span (the minimum is then H)
    for V in (vertical, w * length * (0.5 + 0.5 * where)):
        lower = V - w * length
        Hv, Vv, Lv, wv = vec(H, V, length, w)
        assert_allclose(catenary.tension_at_anchor(Hv, Vv), [math.hypot(H, V)], rtol=1e-14, atol=0)
        assert_allclose(
            catenary.tension_at_effector(Hv, Vv, Lv, wv),
            [math.hypot(H, lower)],
            rtol=1e-12,
            atol=1e-9,
        )
        smallest, largest = catenary.tension_extremes(Hv, Vv, Lv, wv)
        dense = np.hypot(H, lower + w * np.linspace(0.0, length, 20001))
        expected_min, expected_max = ref.tension_extremes(H, V, length, w)
        assert_allclose(smallest, [expected_min], rtol=1e-12, atol=1e-9)
        assert_allclose(largest, [expected_max], rtol=1e-12, atol=1e-9)
        # the sampled curve brackets the extremes
        assert dense.min() >= smallest[0] - 1e-9 * (1 + largest[0])
        assert dense.max() <= largest[0] + 1e-9 * (1 + largest[0])


# -- deflection and profile --------------------------------------------------------------------
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(spans())
def test_max_deflection_matches_dense_sampling(case: dict[str, float]) -> None:
    H, d, h, w, inv_ea = (case[k] for k in ("H", "d", "h", "w", "inv_ea"))
    vertical, length = ref.catenary_from_horizontal(H, d, h, w, inv_ea)
    got = catenary.max_deflection(*vec(H, vertical, length, d, h, w, inv_ea))[0]
    expected = ref.max_deflection_brute(H, vertical, length, d, h, w, inv_ea)
    assert_allclose(got, expected, rtol=1e-9, atol=1e-9, err_msg=f"{case}")


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(spans(), st.integers(2, 60))
def test_profile_runs_from_effector_to_anchor_along_the_curve(
    case: dict[str, float], n_points: int
) -> None:
    H, d, h, w, inv_ea = (case[k] for k in ("H", "d", "h", "w", "inv_ea"))
    vertical, length = ref.catenary_from_horizontal(H, d, h, w, inv_ea)
    x, z = catenary.profile(*vec(H, vertical, length, w, inv_ea), n_points)
    assert x.shape == z.shape == (1, n_points)
    x, z = x[0], z[0]
    tol = length_atol(inv_ea) * (1 + length)
    assert_allclose([x[0], z[0]], [0.0, 0.0], rtol=0, atol=tol)
    assert_allclose([x[-1], z[-1]], [d, h], rtol=0, atol=tol)
    assert np.all(np.diff(x) >= -1e-12)  # H > 0: x grows along the cable

    def x_at(s: float) -> float:
        return float(ref.catenary_curve(H, vertical, length, w, inv_ea, np.array(s))[0])

    for xi, zi in zip(x[1:-1], z[1:-1], strict=True):
        s = brentq(
            lambda t, xi=xi: x_at(t) - xi, 0.0, length, xtol=1e-13 * (1 + length), maxiter=500
        )
        z_ref = float(ref.catenary_curve(H, vertical, length, w, inv_ea, np.array(s))[1])
        assert_allclose(zi, z_ref, rtol=0, atol=1e-8 * (1 + length))


def test_profile_broadcasts_over_cables() -> None:
    H = np.array([400.0, 800.0, 1200.0])
    result = catenary.solve_given_horizontal(H, 5.0, 3.0, 2.35, 0.0)
    x, z = catenary.profile(H, result.vertical_force, result.cable_length, 2.35, 0.0, 17)
    assert x.shape == z.shape == (3, 17)
    assert_allclose(x[:, -1], 5.0, rtol=0, atol=1e-9)
    assert_allclose(z[:, -1], 3.0, rtol=0, atol=1e-9)


# -- limiting cases ----------------------------------------------------------------------------
@SETTINGS
@given(spans(elastic=False), st.sampled_from([1e-16, 1e-14, 1e-13]))
@example({"H": 4.0e6, "d": 20.0, "h": 0.0, "w": 20.0, "inv_ea": 0.0}, 1e-13)  # taut, horizontal
def test_infinite_stiffness_gives_the_inextensible_cable(
    case: dict[str, float], inv_ea: float
) -> None:
    H, d, h, w = (case[k] for k in ("H", "d", "h", "w"))
    rigid = catenary.solve_given_horizontal(*vec(H, d, h, w, 0.0))
    stiff = catenary.solve_given_horizontal(*vec(H, d, h, w, inv_ea))
    assert bool(stiff.converged[0])
    # the strain is T / EA <= (H + w L0) inv_ea: the lengths differ by less than L0 T inv_ea
    tension = math.hypot(H, float(rigid.vertical_force[0]))
    bound = float(rigid.cable_length[0]) * tension * inv_ea
    assert_allclose(
        stiff.cable_length, rigid.cable_length, rtol=0, atol=LENGTH_ATOL_ELASTIC + bound
    )
    # The stretch changes V by a real amount proportional to the compliance (1e-5 N for a taut
    # horizontal 20 m cable at inv_ea = 1e-13): measure that rate at a 1000x larger compliance,
    # where it is still linear, and allow twice its first-order share beyond the rounding.
    reference = 1e-10
    loose = catenary.solve_given_horizontal(*vec(H, d, h, w, reference))
    rate = abs(float(loose.vertical_force[0] - rigid.vertical_force[0])) / reference
    assert_allclose(
        stiff.vertical_force, rigid.vertical_force, rtol=1e-9, atol=FORCE_ATOL + 2.0 * rate * inv_ea
    )


@pytest.mark.parametrize("inv_ea", [0.0, 4e-7])
@pytest.mark.parametrize("w", [1e-3, 1e-6, 1e-9])
def test_weightless_limit_gives_the_straight_cable(w: float, inv_ea: float) -> None:
    d, h = np.array([3.0, 5.0, 8.0]), np.array([4.0, -1.0, 2.5])
    H = np.array([200.0, 900.0, 2500.0])
    chord = np.hypot(d, h)
    tension = H * chord / d
    result = catenary.solve_given_horizontal(H, d, h, w, inv_ea)
    assert np.all(result.converged)
    # sag length of a shallow catenary ~ w^2 d^2 L / (24 H^2): below 1e-12 m here
    straight_length = chord / (1.0 + tension * inv_ea)
    sag_bound = float(np.max((w * chord) ** 2 * chord / (24 * H**2) * 2))
    assert_allclose(
        result.cable_length, straight_length, rtol=0, atol=length_atol(inv_ea) + sag_bound
    )
    # V = H h / d + (about half the cable's weight)
    assert_allclose(
        result.vertical_force,
        H * h / d + w * chord / 2,
        rtol=0,
        atol=FORCE_ATOL + float(np.max(w * chord)),
    )


@pytest.mark.parametrize("inv_ea", [0.0, 4e-7])
def test_zero_weight_is_the_straight_cable(inv_ea: float) -> None:
    # a massless cable (linear_density = 0 is a valid Cable) must not divide by zero
    d, h, H = np.array([3.0, 5.0]), np.array([4.0, -1.0]), np.array([200.0, 900.0])
    chord = np.hypot(d, h)
    result = catenary.solve_given_horizontal(H, d, h, 0.0, inv_ea)
    assert np.all(result.converged)
    assert_allclose(
        result.cable_length,
        chord / (1 + H * chord / d * inv_ea),
        rtol=0,
        atol=LENGTH_ATOL_INEXTENSIBLE,
    )
    assert_allclose(result.vertical_force, H * h / d, rtol=0, atol=FORCE_ATOL)
    deflection = catenary.max_deflection(
        H, result.vertical_force, result.cable_length, d, h, 0.0, inv_ea
    )
    assert_allclose(deflection, 0.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("inv_ea", [0.0, 4e-7])
def test_elastic_cable_is_shorter_than_the_rigid_one(inv_ea: float) -> None:
    rigid = catenary.solve_given_horizontal(*vec(800.0, 5.0, 3.0, 2.35, 0.0))
    other = catenary.solve_given_horizontal(*vec(800.0, 5.0, 3.0, 2.35, inv_ea))
    if inv_ea == 0:
        assert_allclose(other.cable_length, rigid.cable_length, rtol=0, atol=0)
    else:
        assert float(other.cable_length[0]) < float(rigid.cable_length[0])
