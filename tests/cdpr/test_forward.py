"""Forward kinematics with sag: round trips through the coupled statics, agreement with fsolve on
the same equations, the straight models, statuses and the shape of the result."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import fields

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from numpy.testing import assert_allclose

from cdpr import compiled, presets
from cdpr.forward import FKResult, forward_kinematics
from cdpr.forward import solve as forward
from cdpr.forward.chords import Cables
from cdpr.forward.newton import linearise
from cdpr.options import CABLE_MODELS
from cdpr.robot import Cable, Robot
from cdpr.statics import inverse_kinematics
from cdpr.tension import TENSION_METHODS
from tests.cdpr import reference as ref
from tests.cdpr.conftest import robot_and_poses

POSE_ATOL = 1e-9  # m (issue 11)
FORCE_ATOL = 1e-6  # N
TENSIONS = ("horizontal_tension", "vertical_force", "tension_anchor", "tension_effector")
# each example runs the coupled IK of a random robot (SLSQP in places: most of the time these
# tests take) and a per-pose reference: few examples, no shrinking
RANDOM = settings(
    max_examples=10,
    deadline=None,
    phases=[Phase.explicit, Phase.reuse, Phase.generate],
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def paper_poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([-3.5, -3.5, 0.2]) + rng.random((n, 3)) * np.array([7.0, 7.0, 2.8])


def equilibrium_tolerance(robot: Robot) -> float:
    return 1e-9 * (1.0 + float(np.linalg.norm(robot.wrench)))


def coupled(robot: Robot, poses: np.ndarray, method: str = "lp"):
    with np.errstate(all="ignore"):
        ik = inverse_kinematics(robot, poses, tension_method=method, statics="coupled")
    return ik.take(ik.ok)


def check_round_trip(robot: Robot, ik, fk: FKResult, *, tension_rtol: float) -> None:
    where = f"robot={robot.to_dict()!r} poses={ik.poses.tolist()!r} status={fk.status.tolist()}"
    assert fk.status.tolist() == ["ok"] * ik.poses.shape[0], where
    assert_allclose(fk.poses, ik.poses, rtol=0, atol=POSE_ATOL, err_msg=where)
    for name in TENSIONS:
        assert_allclose(
            getattr(fk, name),
            getattr(ik, name),
            rtol=tension_rtol,
            atol=FORCE_ATOL,
            err_msg=f"{name} {where}",
        )
    assert_allclose(fk.chord_length, ik.chord_length, rtol=0, atol=POSE_ATOL, err_msg=where)
    assert_allclose(fk.sag_length, ik.sag_length, rtol=0, atol=POSE_ATOL, err_msg=where)
    assert np.all(fk.residual_force <= equilibrium_tolerance(robot)), where
    assert np.all(np.abs(fk.length_residual) <= 1e-10 * (1.0 + fk.chord_length)), where
    # the coupled IK keeps every tension within the limits; the same state is within them
    assert np.all(fk.within_limits), where


@pytest.mark.parametrize("preset", ["paper", "paper-elastic"])
@pytest.mark.parametrize("method", TENSION_METHODS)
def test_round_trip_paper(preset: str, method: str) -> None:
    robot = presets.get(preset)
    ik = coupled(robot, paper_poses(300, seed=5), method)
    assert ik.poses.shape[0] > 280
    fk = forward_kinematics(robot, ik.cable_length)
    check_round_trip(robot, ik, fk, tension_rtol=1e-9)


@pytest.mark.parametrize("elastic", [False, True, None])
@RANDOM
@given(case=robot_and_poses(max_poses=2, elastic=None))
def test_round_trip_random_robots(elastic: bool | None, case: tuple[Robot, np.ndarray]) -> None:
    robot, poses = case
    if elastic is not None:  # all cables inextensible, or all elastic
        cable = (
            robot.cable
            if (robot.cable.axial_stiffness is not None) == elastic
            else Cable(robot.cable.linear_density, 1e7 if elastic else None)
        )
        robot = robot.with_changes(cable=cable, cable_overrides=None)
    ik = coupled(robot, poses)
    if ik.poses.shape[0] == 0:
        return
    fk = forward_kinematics(robot, ik.cable_length)
    # a taut cable's tension follows from a sag of a few micrometres: 1e-7 relative
    check_round_trip(robot, ik, fk, tension_rtol=1e-7)


def test_matches_fsolve_on_lengths_no_statics_chose() -> None:
    """Lengths of the paper's decoupled statics and perturbed coupled ones: no IK equilibrium
    is known, the reference solves the same equations from the commanded pose."""
    robot = presets.paper()
    poses = paper_poses(6, seed=8)
    decoupled = inverse_kinematics(robot, poses, statics="decoupled").cable_length
    rng = np.random.default_rng(2)
    perturbed = coupled(robot, poses).cable_length + rng.uniform(-5e-3, 5e-3, (6, 4))
    for lengths in (decoupled, perturbed):
        fk = forward_kinematics(robot, lengths)
        for k in range(lengths.shape[0]):
            expected = ref.forward_reference(robot, lengths[k], poses[k])
            assert expected.success, expected.message
            assert fk.status[k] == "ok"
            assert_allclose(fk.poses[k], expected.pose, rtol=0, atol=1e-8)
            assert_allclose(
                fk.horizontal_tension[k], expected.horizontal, rtol=1e-7, atol=FORCE_ATOL
            )
            assert_allclose(fk.vertical_force[k], expected.vertical, rtol=1e-7, atol=FORCE_ATOL)


@RANDOM
@given(case=robot_and_poses(max_poses=2, elastic=None))
def test_random_robots_match_fsolve_on_perturbed_lengths(case: tuple[Robot, np.ndarray]) -> None:
    robot, poses = case
    ik = coupled(robot, poses)
    rng = np.random.default_rng(0)
    for k in range(ik.poses.shape[0]):
        # lengthen every cable by up to 1 %: its inextensible cables still reach a common point
        lengths = ik.cable_length[k] * (1.0 + 0.01 * rng.random(robot.n_cables))
        fk = forward_kinematics(robot, lengths)
        expected = ref.forward_reference(robot, lengths, ik.poses[k])
        where = f"robot={robot.to_dict()!r} lengths={lengths.tolist()!r}"
        if expected.success:  # the equilibrium is unique: fsolve's root is the core's answer
            assert fk.status[0] == "ok", where
            scale = 1.0 + float(np.max(np.abs(robot.anchors)))
            assert_allclose(fk.poses[0], expected.pose, rtol=0, atol=1e-9 * scale, err_msg=where)
            assert_allclose(
                fk.horizontal_tension[0],
                expected.horizontal,
                rtol=1e-6,
                atol=FORCE_ATOL,
                err_msg=where,
            )
        if fk.status[0] == "ok":
            assert fk.residual_force[0] <= equilibrium_tolerance(robot), where


@pytest.mark.parametrize("preset", ["paper", "paper-elastic"])
def test_equilibrium_is_stable_and_its_stiffness_matches_finite_differences(preset: str) -> None:
    """The effector's stiffness K = -dF/dP is positive definite (docs/physics.md: the energy is
    convex, so the equilibrium is unique and stable); the core's K equals the reference's."""
    robot = presets.get(preset)
    ik = coupled(robot, paper_poses(5, seed=4))
    fk = forward_kinematics(robot, ik.cable_length)
    k, m = ik.cable_length.shape
    cables = Cables(
        ik.cable_length,
        np.broadcast_to(robot.weight_per_length, (k, m)),
        np.broadcast_to(robot.inverse_stiffness, (k, m)),
    )
    lin = linearise(robot, cables, fk.poses, fk.horizontal_tension, fk.vertical_force)
    s00, s01, s02, s11, s12, s22 = lin.stiffness
    core = np.array([[s00, s01, s02], [s01, s11, s12], [s02, s12, s22]]).transpose(2, 0, 1)
    for j in range(k):
        expected = ref.reference_stiffness(robot, ik.cable_length[j], fk.poses[j])
        # central differences of a stiffness that varies as fast as a taut cable's: 1e-4
        scale = float(np.max(np.abs(expected)))
        assert_allclose(expected, expected.T, rtol=0, atol=1e-4 * scale)
        assert_allclose(core[j], expected, rtol=0, atol=1e-4 * scale)
        assert np.all(np.linalg.eigvalsh(core[j]) > 0)


def test_the_start_does_not_change_the_answer() -> None:
    robot = presets.paper()
    ik = coupled(robot, paper_poses(20, seed=6))
    default = forward_kinematics(robot, ik.cable_length)
    rng = np.random.default_rng(1)
    for offset in (0.05, 0.5):
        starts = ik.poses + rng.normal(scale=offset, size=ik.poses.shape)
        moved = forward_kinematics(robot, ik.cable_length, initial_poses=starts)
        assert moved.ok.all()
        assert_allclose(moved.poses, default.poses, rtol=0, atol=POSE_ATOL)
    # a non-finite start row falls back to the straight start
    starts = ik.poses.copy()
    starts[3] = np.nan
    assert_allclose(
        forward_kinematics(robot, ik.cable_length, initial_poses=starts).poses,
        default.poses,
        rtol=0,
        atol=POSE_ATOL,
    )


def test_the_globalised_solver_settles_what_newton_does_not(monkeypatch) -> None:
    """Every row through the fallback (the first Newton reported as failing): into the
    lengths' reach, down the energy, then Newton again from there (cdpr.forward.globalised)."""
    robot = presets.paper()
    ik = coupled(robot, paper_poses(12, seed=9))
    original = forward.catenary_newton
    calls = []

    def failing_once(*args, **kwargs):
        result = original(*args, **kwargs)
        calls.append(1)
        return dataclasses.replace(result, converged=np.zeros_like(result.converged))

    monkeypatch.setattr(forward, "catenary_newton", failing_once)
    monkeypatch.setattr(
        compiled.switch, "_enabled", False
    )  # the patched reference Newton runs first
    starts = ik.poses + np.array([0.3, -0.4, 0.5])
    fk = forward_kinematics(robot, ik.cable_length, initial_poses=starts)
    assert len(calls) == 1
    check_round_trip(robot, ik, fk, tension_rtol=1e-9)


def test_lengths_that_reach_no_common_point_are_unreachable() -> None:
    robot = presets.paper()
    anchors = robot.anchors
    diagonal = float(np.linalg.norm(anchors[0] - anchors[2]))  # cables 1 and 3, opposite corners
    half = 0.5 * diagonal
    rows = np.array(
        [
            [3.0, 3.0, 3.0, 3.0],  # the four balls do not meet
            [half - 5e-4, 7.0, half - 5e-4, 7.0],  # cables 1 and 3 miss each other by 1 mm
            [half + 5e-4, 7.0, half + 5e-4, 7.0],  # a lens 1 mm thick: both nearly taut, reached
        ]
    )
    fk = forward_kinematics(robot, rows)
    assert fk.status.tolist() == ["unreachable", "unreachable", "ok"]
    assert np.all(np.isnan(fk.poses[:2]))
    assert fk.residual_force[2] <= equilibrium_tolerance(robot)
    assert np.all(fk.chord_length[2] < rows[2])
    # an elastic cable reaches anywhere: the same lengths stretch
    elastic = forward_kinematics(presets.paper_elastic(), rows[:2])
    assert elastic.status.tolist() == ["ok", "ok"]


def test_tension_limits_are_reported_not_enforced() -> None:
    robot = presets.paper()
    ik = coupled(robot, np.array([[0.5, 0.3, 1.0]]))
    lengths = ik.cable_length.copy()
    lengths[0, 0] += 0.1  # 10 cm more of cable 1: the effector moves off, cable 3 slackens
    fk = forward_kinematics(robot, lengths)
    assert fk.status.tolist() == ["ok"]
    assert not fk.within_limits[0]
    assert np.min(fk.tension_effector[0]) < 0.5 * robot.tension_limits[0]
    assert fk.residual_force[0] <= equilibrium_tolerance(robot)


@pytest.mark.parametrize("cable_model", CABLE_MODELS)
def test_bad_rows_are_a_status_and_do_not_touch_the_others(cable_model: str) -> None:
    robot = presets.paper()
    good = coupled(robot, paper_poses(2, seed=3)).cable_length
    rows = np.vstack(
        [good[0], [np.nan, 5, 5, 5], [5, -1, 5, 5], [5, 5, 0, 5], [5, 5, 5, np.inf], good[1]]
    )
    fk = forward_kinematics(robot, rows, cable_model=cable_model)
    assert fk.status.tolist() == ["ok"] + ["invalid"] * 4 + ["ok"]
    alone = forward_kinematics(robot, good, cable_model=cable_model)
    assert_allclose(fk.poses[[0, 5]], alone.poses, rtol=0, atol=1e-12)
    for f in fields(FKResult):
        value = getattr(fk, f.name)
        if f.name == "cable_length":
            assert_allclose(value, rows, rtol=0, atol=0)  # the input, as given
        elif value.dtype.kind == "f":
            assert np.all(np.isnan(value[1:5])), f.name
    assert not fk.within_limits[1:5].any()


def test_shapes_single_rows_and_blocks(monkeypatch) -> None:
    robot = presets.paper()
    ik = coupled(robot, paper_poses(20, seed=7))
    batch = forward_kinematics(robot, ik.cable_length)
    one = forward_kinematics(robot, ik.cable_length[4])
    assert one.poses.shape == (1, 3) and one.horizontal_tension.shape == (1, 4)
    assert_allclose(one.poses[0], batch.poses[4], rtol=0, atol=1e-12)
    monkeypatch.setattr(forward, "CHUNK_POSES", 6)
    blocked = forward_kinematics(robot, ik.cable_length)
    for f in fields(FKResult):
        np.testing.assert_array_equal(getattr(blocked, f.name), getattr(batch, f.name))
    empty = forward_kinematics(robot, np.empty((0, 4)))
    assert empty.poses.shape == (0, 3) and empty.status.shape == (0,)


def test_to_columns_is_json_ready() -> None:
    robot = presets.paper()
    rows = np.vstack([coupled(robot, paper_poses(1, seed=2)).cable_length, [np.nan] * 4])
    columns = forward_kinematics(robot, rows).to_columns()
    assert set(columns) == {f.name for f in fields(FKResult)}
    parsed = json.loads(json.dumps(columns, allow_nan=False))
    assert parsed["status"] == ["ok", "invalid"]
    assert parsed["poses"][1] == [None, None, None]
    assert parsed["within_limits"] == [True, False]
    assert len(parsed["tension_effector"][0]) == 4
    chosen = forward_kinematics(robot, rows).to_columns(["status", "poses"], as_lists=False)
    assert list(chosen) == ["status", "poses"] and chosen["status"] == ["ok", "invalid"]
    assert chosen["poses"].dtype == np.float64 and np.isnan(chosen["poses"][1]).all()


@pytest.mark.parametrize(
    ("lengths", "message"),
    [
        (np.ones(5), "cable_lengths"),
        (np.ones((2, 3)), r"shape \(4,\) or \(n, 4\)"),
        (np.ones((2, 2, 4)), "cable_lengths"),
        ([["a", "b", "c", "d"]], "cable_lengths"),
    ],
)
def test_malformed_lengths_name_the_argument(lengths: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        forward_kinematics(presets.paper(), lengths)  # type: ignore[arg-type]


def test_other_bad_arguments_name_themselves() -> None:
    robot = presets.paper()
    with pytest.raises(ValueError, match="cable_model"):
        forward_kinematics(robot, np.full(4, 6.0), cable_model="rigid")
    with pytest.raises(ValueError, match="initial_poses"):
        forward_kinematics(robot, np.full((2, 4), 6.0), initial_poses=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="initial_poses"):
        forward_kinematics(robot, np.full((2, 4), 6.0), initial_poses="here")


# ----------------------------------------------------------------------------------------------
# Straight cables and limiting cases
# ----------------------------------------------------------------------------------------------
@RANDOM
@given(case=robot_and_poses(max_poses=3, elastic=False))
def test_straight_inextensible_is_the_least_squares_pose(case: tuple[Robot, np.ndarray]) -> None:
    robot, poses = case
    chords = np.linalg.norm(robot.anchors[None, :, :] - poses[:, None, :], axis=2)
    # consistent lengths: the pose itself, with no misfit
    exact = forward_kinematics(robot, chords, cable_model="straight", initial_poses=poses)
    assert exact.ok.all()
    assert_allclose(exact.poses, poses, rtol=0, atol=POSE_ATOL)
    assert_allclose(exact.length_residual, 0.0, rtol=0, atol=1e-10)
    # inconsistent lengths: scipy's least squares from the same start
    rng = np.random.default_rng(4)
    lengths = chords * (1.0 + 0.02 * rng.random(chords.shape))
    fk = forward_kinematics(robot, lengths, cable_model="straight", initial_poses=poses)
    for k in range(poses.shape[0]):
        expected = ref.straight_least_squares(robot, lengths[k], poses[k])
        assert_allclose(fk.poses[k], expected, rtol=0, atol=1e-8)
        assert_allclose(
            fk.length_residual[k],
            np.linalg.norm(robot.anchors - expected, axis=1) - lengths[k],
            rtol=0,
            atol=1e-8,
        )
    # the least-norm tensions hold the pose (unique for three cables)
    assert np.all(fk.residual_force[fk.ok] <= equilibrium_tolerance(robot))


def test_straight_three_cables_have_the_unique_tensions() -> None:
    robot = Robot(
        anchors=[[3.0, 0.0, 4.0], [-1.5, 2.6, 4.5], [-1.5, -2.6, 3.5]],
        cable=Cable(0.1),
        tension_limits=(1.0, 5000.0),
        end_effector_mass=50.0,
    )
    pose = np.array([0.2, -0.1, 1.0])
    chords = np.linalg.norm(robot.anchors - pose, axis=1)
    fk = forward_kinematics(robot, chords, cable_model="straight")
    assert_allclose(fk.poses[0], pose, rtol=0, atol=POSE_ATOL)
    straight = inverse_kinematics(robot, pose, cable_model="straight")
    assert_allclose(fk.tension_effector, straight.tension_effector, rtol=1e-10, atol=1e-9)


def weightless(robot: Robot, stiffness: float | None) -> Robot:
    return robot.with_changes(cable=Cable(0.0, stiffness), cable_overrides=None)


def test_straight_elastic_round_trip_and_reference() -> None:
    robot = weightless(presets.paper(), 2.5e6)
    poses = paper_poses(40, seed=11)
    ik = inverse_kinematics(robot, poses, tension_method="min_norm")  # stretched straight cables
    ik = ik.take(ik.ok)
    for cable_model in CABLE_MODELS:  # weightless cables hang straight in either model
        fk = forward_kinematics(robot, ik.cable_length, cable_model=cable_model)
        assert fk.ok.all()
        assert_allclose(fk.poses, ik.poses, rtol=0, atol=POSE_ATOL)
        assert_allclose(fk.tension_effector, ik.tension_effector, rtol=1e-7, atol=FORCE_ATOL)
        assert_allclose(fk.length_residual, 0.0, rtol=0, atol=1e-12)
    longer = ik.cable_length[:5] * np.array([1.0, 1.0, 1.0, 1.003])  # some cables go slack
    fk = forward_kinematics(robot, longer, cable_model="straight")
    for k in range(5):
        ok, expected = ref.straight_elastic_equilibrium(robot, longer[k], ik.poses[k])
        assert ok
        assert_allclose(fk.poses[k], expected, rtol=0, atol=1e-9)
    slack = fk.tension_effector == 0.0
    assert slack.any()
    assert np.all(fk.length_residual[slack] < 0)  # a slack cable is longer than its chord
    assert_allclose(fk.length_residual[~slack], 0.0, rtol=0, atol=1e-12)


def test_vanishing_weight_tends_to_straight_elastic_cables() -> None:
    base = presets.paper_elastic()
    poses = paper_poses(10, seed=12)
    straight = weightless(base, 2.5e6)
    ik = inverse_kinematics(straight, poses, tension_method="min_norm")
    ik = ik.take(ik.ok)
    light = base.with_changes(cable=Cable(1e-6, 2.5e6))
    fk = forward_kinematics(light, ik.cable_length)
    assert fk.ok.all()
    assert_allclose(fk.poses, ik.poses, rtol=0, atol=1e-7)
    assert_allclose(fk.tension_effector, ik.tension_effector, rtol=1e-4, atol=1e-3)


def test_infinite_stiffness_gives_the_inextensible_answer() -> None:
    robot = presets.paper()
    ik = coupled(robot, paper_poses(20, seed=13))
    rigid = forward_kinematics(robot, ik.cable_length)
    stiff = forward_kinematics(robot.with_changes(cable=Cable(0.24, 1e16, 0.008)), ik.cable_length)
    assert stiff.ok.all()
    assert_allclose(stiff.poses, rigid.poses, rtol=0, atol=1e-8)
    assert_allclose(stiff.tension_effector, rigid.tension_effector, rtol=1e-3, atol=1e-3)


def test_regression_a_short_taut_cable_is_resolved_to_rounding() -> None:
    """17 cm of cable 1 at 1.4 kN (the decoupled lengths at (3.9, 3.9, 3.9)): a stiffness of
    ~1e13 N/m, so one ulp of P is 0.01 N of force; the fast Newton diverged and the
    polishing one never met a relative force tolerance."""
    robot = presets.paper()
    pose = np.array([3.9, 3.9, 3.9])
    lengths = inverse_kinematics(robot, pose, statics="decoupled").cable_length
    fk = forward_kinematics(robot, lengths)
    assert fk.status.tolist() == ["ok"]
    assert np.linalg.norm(fk.poses[0] - pose) < 1e-3
    assert np.all(np.abs(fk.length_residual) <= 1e-12)
    assert fk.residual_force[0] < 0.1


def test_closure_given_length_and_its_jacobian_match_the_reference() -> None:
    """The catenary block of forward kinematics: residuals and the symmetric (H, V) Jacobian
    against the reference's Irvine equations differentiated by a complex step."""
    from cdpr import catenary

    rng = np.random.default_rng(3)
    n = 40
    H = 10.0 ** rng.uniform(0, 3.5, n)
    V = rng.uniform(-0.5, 1.5, n) * 300.0
    L0 = rng.uniform(1.0, 12.0, n)
    w = rng.uniform(0.05, 5.0, n)
    inv_ea = np.where(rng.random(n) < 0.5, 0.0, 10.0 ** rng.uniform(-9, -5, n))
    d = rng.uniform(0.5, 8.0, n)
    h = rng.uniform(-3.0, 8.0, n)
    closure = catenary.closure_given_length(H, V, L0, d, h, w, inv_ea)
    for i in range(n):

        def span(x, i=i):
            return np.array(ref.irvine_span(x[0], x[1], L0[i], w[i], inv_ea[i]))

        x = np.array([H[i], V[i]])
        expected = span(x.astype(complex)).real
        scale = 1.0 + L0[i]
        assert_allclose(
            [closure.span_residual[i], closure.rise_residual[i]],
            expected - [d[i], h[i]],
            rtol=0,
            atol=1e-12 * scale,
        )
        jacobian = ref._complex_step_jacobian(span, x)
        assert_allclose(
            [
                [closure.span_by_h[i], closure.span_by_v[i]],
                [closure.span_by_v[i], closure.rise_by_v[i]],
            ],
            jacobian,
            rtol=1e-9,
            atol=1e-15 * scale,
        )
        assert_allclose(closure.effector_force[i], V[i] - w[i] * L0[i], rtol=1e-15, atol=1e-12)
