"""The compiled kernels (cdpr.compiled) against the numpy reference they stand for.

Every field of every pose must agree to 1e-12 relative: |compiled - reference| <= 1e-12 (|reference|
+ scale), the scale being the cable's chord for lengths (the sag and the deflection are small
differences of lengths, so their own size is no measure of the rounding) and 1 + |W| for forces;
the statuses must be equal, including infeasible, invalid and not-converged rows.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cdpr import compiled, presets
from cdpr.anfis import ANFIS, predictor
from cdpr.forward import FK_FIELDS, FORCE_TOLERANCE, FKResult, forward_kinematics
from cdpr.forward.chords import Cables
from cdpr.forward.newton import force_floor, linearise
from cdpr.robot import Cable, Robot
from cdpr.statics import IK_FIELDS, IKResult, inverse_kinematics
from tests.cdpr.conftest import robot_and_poses

pytestmark = pytest.mark.skipif(not compiled.AVAILABLE, reason="numba is not installed")

RTOL = 1e-12
LENGTHS = ("chord_length", "cable_length", "sag_length", "max_deflection")


def assert_same_ik(robot: Robot, got: IKResult, want: IKResult) -> None:
    np.testing.assert_array_equal(got.status, want.status)
    np.testing.assert_array_equal(got.poses, want.poses)
    chord = want.chord_length
    load = 1.0 + float(np.linalg.norm(robot.wrench))
    for name in IK_FIELDS[2:]:
        a, b = getattr(got, name), getattr(want, name)
        assert a.shape == b.shape, name
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
        scale = chord if name in LENGTHS else load
        error = np.where(np.isnan(b), 0.0, np.abs(a - b) / (np.abs(b) + scale))
        assert np.all(error <= RTOL), f"{name}: {np.nanmax(error):.2e}"


def both(robot: Robot, poses: np.ndarray, **options: str) -> tuple[IKResult, IKResult]:
    with compiled.use_compiled(True):
        got = inverse_kinematics(robot, poses, **options)
    with compiled.use_compiled(False):
        want = inverse_kinematics(robot, poses, **options)
    return got, want


def eight_cables() -> Robot:
    """The paper's frame with four more anchors at mid-edges, lower (an 8-cable robot)."""
    base = presets.paper()
    extra = np.array([[0.0, 4.0, 3.0], [-4.0, 0.0, 3.0], [0.0, -4.0, 3.0], [4.0, 0.0, 3.0]])
    return base.with_changes(name="eight", anchors=np.vstack([base.anchors, extra]))


def mixed_cables() -> Robot:
    """Four cables of different kinds: elastic, inextensible, weightless, stiff and heavy."""
    base = presets.paper()
    return base.with_changes(
        name="mixed",
        cable_overrides=(
            Cable(linear_density=0.24, axial_stiffness=2.5e6),
            None,
            Cable(linear_density=0.0),
            Cable(linear_density=2.0, axial_stiffness=1e8),
        ),
    )


ROBOTS = {
    "paper": presets.paper,
    "paper-elastic": presets.paper_elastic,
    "eight": eight_cables,
    "mixed": mixed_cables,
    "weightless": lambda: presets.paper().with_changes(cable=Cable(linear_density=0.0)),
    "weightless-elastic": lambda: presets.paper().with_changes(
        cable=Cable(linear_density=0.0, axial_stiffness=1e6)
    ),
}


def grid_poses(robot: Robot, n: int = 400) -> np.ndarray:
    """Poses over and beyond the frame (feasible, infeasible), on and near anchors, NaN."""
    rng = np.random.default_rng(5)
    low = robot.anchors.min(axis=0) - 0.5
    high = robot.anchors.max(axis=0) + 0.2
    low[2] = -1.0
    poses = rng.uniform(low, high, (n, 3))
    poses[0] = robot.anchors[0]  # on an anchor: invalid
    poses[1] = robot.anchors[1] - [0.0, 0.0, 0.5]  # right under an anchor: a vertical cable
    poses[2] = [np.nan, 0.0, 1.0]
    poses[3] = [np.inf, 0.0, 1.0]
    poses[4] = [0.0, 0.0, 1.0]
    return poses


@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("method", ["lp", "min_norm", "closed_form"])
@pytest.mark.parametrize("cable_model", ["catenary", "straight"])
def test_ik_equals_reference_on_every_robot_kind(name: str, method: str, cable_model: str) -> None:
    robot = ROBOTS[name]()
    n = 60 if (robot.n_cables != 4 or method == "closed_form") else 400
    got, want = both(robot, grid_poses(robot, n), tension_method=method, cable_model=cable_model)
    statuses = set(want.status.tolist())
    assert {"ok", "invalid"} <= statuses
    assert_same_ik(robot, got, want)


def test_ik_statuses_cover_infeasible_and_not_converged() -> None:
    # Heavy, soft cables whose tension may fall to zero: many catenaries do not converge.
    for cable, low in ((Cable(20.0, 1e5), 0.0), (Cable(50.0, 1e3), 1e-6), (Cable(1.0, 1e5), 1e-3)):
        robot = presets.paper().with_changes(cable=cable, tension_limits=(low, 3000.0))
        for method in ("lp", "min_norm"):
            got, want = both(robot, grid_poses(robot, 400), tension_method=method)
            assert {"ok", "infeasible", "invalid"} <= set(want.status.tolist())
            assert_same_ik(robot, got, want)
    robot = presets.paper().with_changes(cable=Cable(20.0, 1e5), tension_limits=(0.0, 3000.0))
    got, want = both(robot, grid_poses(robot, 400))
    assert (want.status == "not_converged").sum() > 100
    assert_same_ik(robot, got, want)


@settings(max_examples=60, deadline=None)
@given(case=robot_and_poses(massless=None), method=st.sampled_from(["lp", "min_norm"]))
def test_ik_equals_reference_on_random_robots(case: tuple[Robot, np.ndarray], method: str) -> None:
    robot, poses = case
    got, want = both(robot, poses, tension_method=method)
    assert_same_ik(robot, got, want)


def test_one_pose_and_a_batch_agree_and_results_are_independent() -> None:
    robot = presets.paper()
    poses = grid_poses(robot, 50)
    batch = inverse_kinematics(robot, poses)
    for p in (4, 10, 20):
        single = inverse_kinematics(robot, poses[p])
        assert_same_ik(robot, single, batch.take([p]))
    single.status[0] = "invalid"  # a result owns its arrays: no kernel state is shared
    assert inverse_kinematics(robot, poses[20]).status[0] == batch.status[20]


def test_switch_forces_the_reference(monkeypatch: pytest.MonkeyPatch) -> None:
    from cdpr.compiled import ik

    calls = []
    monkeypatch.setattr(ik, "solve", lambda *a: calls.append(1) or ik.solve(*a))
    with compiled.use_compiled(False):
        inverse_kinematics(presets.paper(), [0.0, 0.0, 1.0])
    assert not calls
    assert compiled.enabled() == compiled.AVAILABLE


# -- forward kinematics ----------------------------------------------------------------------

FK_LENGTHS = ("poses", "cable_length", "chord_length", "sag_length", "length_residual")


def assert_same_fk(robot: Robot, got: FKResult, want: FKResult) -> None:
    """Statuses equal, poses and lengths to RTOL of the robot's size; the forces to what the
    forward problem can resolve: FORCE_TOLERANCE (1 + |W|), its own contract, or twice the
    reference's force floor at its solution where that is larger (a taut cable is so stiff that
    one ulp of P moves its pull by up to 1e-11 of the load, a light one's far more: the two
    paths' last-bit differences in P show in H and V above 1e-12)."""
    np.testing.assert_array_equal(got.status, want.status)
    np.testing.assert_array_equal(got.within_limits, want.within_limits)
    size = 1.0 + float(np.max(np.abs(robot.anchors)))
    load = 1.0 + float(np.linalg.norm(robot.wrench))
    floor = np.zeros(want.status.shape[0])
    ok = want.ok
    if ok.any():
        L0 = want.cable_length[ok]
        cables = Cables(
            L0,
            np.broadcast_to(robot.weight_per_length, L0.shape),
            np.broadcast_to(robot.inverse_stiffness, L0.shape),
        )
        lin = linearise(
            robot, cables, want.poses[ok], want.horizontal_tension[ok], want.vertical_force[ok]
        )
        # NaN for straight (weightless) cables, whose forces are not the catenary's
        floor[ok] = np.nan_to_num(force_floor(lin.stiffness, want.poses[ok], robot.anchors))
    resolvable = np.maximum(FORCE_TOLERANCE * load, 2.0 * floor)[:, None]
    for name in FK_FIELDS:
        a, b = np.asarray(getattr(got, name)), np.asarray(getattr(want, name))
        if b.dtype.kind != "f":
            continue
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
        difference = np.where(np.isnan(b), 0.0, np.abs(a - b))
        if name in FK_LENGTHS:
            assert np.all(difference <= RTOL * (np.abs(np.nan_to_num(b)) + size)), name
        else:
            bound = resolvable if difference.ndim == 2 else resolvable[:, 0]
            excess = difference / bound
            assert np.all(excess <= 1.0), f"{name}: {np.max(excess):.2e} of what is resolvable"


def fk_both(robot: Robot, lengths: np.ndarray, **options: object) -> tuple[FKResult, FKResult]:
    with compiled.use_compiled(True):
        got = forward_kinematics(robot, lengths, **options)  # type: ignore[arg-type]
    with compiled.use_compiled(False):
        want = forward_kinematics(robot, lengths, **options)  # type: ignore[arg-type]
    return got, want


def fk_lengths(robot: Robot, n: int, statics: str = "decoupled") -> np.ndarray:
    """Lengths of feasible poses, some stretched and shortened (unreachable), and a NaN row."""
    ik = inverse_kinematics(robot, grid_poses(robot, 4 * n), statics=statics)
    lengths = ik.cable_length[ik.ok][:n]
    m = robot.n_cables
    return np.vstack([lengths, lengths[:4] * 1.3, lengths[:4] * 0.7, np.full((1, m), np.nan)])


@pytest.mark.parametrize("name", ["paper", "paper-elastic", "eight", "mixed"])
def test_fk_equals_reference(name: str) -> None:
    robot = ROBOTS[name]()
    lengths = fk_lengths(robot, 40)
    got, want = fk_both(robot, lengths)
    assert {"ok", "invalid"} <= set(want.status.tolist()) or name == "mixed"
    assert_same_fk(robot, got, want)
    # warm starts, some given and some not
    starts = np.where(np.arange(lengths.shape[0])[:, None] % 2, want.poses, np.nan)
    got, want = fk_both(robot, lengths, initial_poses=starts)
    assert_same_fk(robot, got, want)


def test_fk_statuses_cover_unreachable_and_not_converged() -> None:
    robot = presets.paper()
    got, want = fk_both(robot, fk_lengths(robot, 20))
    assert "unreachable" in set(want.status.tolist())
    assert_same_fk(robot, got, want)
    robot = mixed_cables()
    got, want = fk_both(robot, fk_lengths(robot, 10))
    assert "not_converged" in set(want.status.tolist())
    assert_same_fk(robot, got, want)


@settings(max_examples=15, deadline=None)
@given(case=robot_and_poses(max_poses=3))
def test_fk_equals_reference_on_random_robots(case: tuple[Robot, np.ndarray]) -> None:
    robot, poses = case
    lengths = inverse_kinematics(robot, poses).cable_length
    got, want = fk_both(robot, lengths)
    assert_same_fk(robot, got, want)


# -- ANFIS -----------------------------------------------------------------------------------


@pytest.mark.parametrize(("mf_type", "mfs"), [("gauss", 3), ("gauss", 2), ("gbell", 3)])
def test_anfis_prediction_equals_reference(mf_type: str, mfs: int) -> None:
    robot = presets.paper()
    rng = np.random.default_rng(3)
    X = rng.uniform(robot.workspace_box[0], robot.workspace_box[1], (300, 3))  # type: ignore[index]
    Y = inverse_kinematics(robot, X, cable_model="straight").chord_length
    model = ANFIS(mfs_per_input=mfs, mf_type=mf_type, epochs=2).fit(X, Y)
    assert model._predictor()._compiled is not None
    tests = rng.uniform(-8.0, 8.0, (200, 3))
    tests[:3] *= 1e4  # far outside: the poses the predictor hands to engine.evaluate
    assert predictor.COMPILED_POSES >= 100
    for Z in (tests[:100], tests[:1], tests[5:12], X[:100], X):
        with compiled.use_compiled(True):
            got = model.predict(Z)
        with compiled.use_compiled(False):
            want = model.predict(Z)
        scale = float(np.max(np.abs(want)))
        assert np.max(np.abs(got - want)) <= RTOL * scale


def test_fk_rows_the_compiled_newton_leaves_go_to_the_globalised_solver(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Every row reported failed by the compiled Newton is settled as by the reference."""
    from cdpr.compiled import forward as compiled_forward

    robot = presets.paper()
    lengths = fk_lengths(robot, 6, statics="coupled")[:6]
    original = compiled_forward.start_and_newton

    def failing(*args: object) -> object:
        P0, result = original(*args)  # type: ignore[arg-type]
        return P0, dataclasses.replace(result, converged=np.zeros_like(result.converged))

    monkeypatch.setattr(compiled_forward, "start_and_newton", failing)
    got, want = fk_both(robot, lengths)
    assert np.all(want.ok)
    assert_same_fk(robot, got, want)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_extreme_inputs_equal_reference(name: str) -> None:
    """Huge, tiny and boundary poses and lengths: the same statuses and numbers."""
    robot = ROBOTS[name]()
    a = robot.anchors[0]
    poses = np.array(
        [
            [1e300, 0.0, 0.0],
            [-1e300, 1e300, 1e300],
            [1e-300, 0.0, 1.0],
            [0.0, 0.0, 1e154],
            [0.0, 0.0, -1e154],
            a - [0.0, 0.0, 1e-12],
            a - [0.0, 0.0, 1e-6],
            [0.0, 0.0, a[2]],
            a - [0.5, 0.5, 0.1],
        ]
    )
    for method in ("lp", "min_norm", "closed_form"):
        for cable_model in ("catenary", "straight"):
            got, want = both(robot, poses, tension_method=method, cable_model=cable_model)
            assert_same_ik(robot, got, want)
    m = robot.n_cables
    lengths = np.array([[1e300] * m, [1e-300] * m, [5.0] * m, [1e10] * m, [0.0] * m, [-1.0] * m])
    got, want = fk_both(robot, lengths)
    assert_same_fk(robot, got, want)
