"""Sag-aware inverse kinematics against the per-pose references (fsolve catenary, SLSQP statics)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from numpy.testing import assert_allclose

from cdpr import presets
from cdpr.robot import Cable, Robot
from cdpr.statics import CABLE_MODELS, STATICS, inverse_kinematics
from cdpr.tension import TENSION_METHODS, distribute
from tests.cdpr import reference as ref
from tests.cdpr.conftest import robot_and_poses

LENGTH_ATOL_INEXTENSIBLE = 1e-9  # m (issue 2)
LENGTH_ATOL_ELASTIC = 1e-8  # m (issue 2)
FORCE_ATOL = 1e-6  # N (issue 2)
FORCE_RTOL = 1e-11  # fsolve-polished V of forces up to ~1e4 N
PER_CABLE = (
    "chord_length",
    "cable_length",
    "sag_length",
    "max_deflection",
    "horizontal_tension",
    "vertical_force",
    "tension_anchor",
    "tension_effector",
)

# no shrinking: each example costs fsolve/SLSQP per cable, and shrinking a failure would take
# minutes; the failure messages print the whole robot and pose instead
RANDOM = settings(
    max_examples=25,
    deadline=None,
    phases=[Phase.explicit, Phase.reuse, Phase.generate],
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def equilibrium_tolerance(robot: Robot) -> float:
    """Issue 2: residual force below 1e-9 N (1 + |W|)."""
    return 1e-9 * (1.0 + float(np.linalg.norm(robot.wrench)))


def length_atol(robot: Robot) -> float:
    return LENGTH_ATOL_ELASTIC if robot.is_elastic else LENGTH_ATOL_INEXTENSIBLE


def describe(robot: Robot, pose: np.ndarray, **extra: object) -> str:
    return f"robot={robot.to_dict()!r} pose={pose.tolist()!r} {extra}"


def paper_poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([-3.5, -3.5, 0.2]) + rng.random((n, 3)) * np.array([7.0, 7.0, 2.8])


def check_cable_states(
    robot: Robot, pose: np.ndarray, result, k: int, *, horizontal: np.ndarray | None = None
) -> ref.CableStateReference:
    """Every per-cable output of row k against the fsolve catenary at the row's own H."""
    where = describe(robot, pose)
    geometry = ref.pose_geometry(robot, pose)
    if horizontal is None:
        horizontal = result.horizontal_tension[k]
    states = ref.cable_states(robot, pose, np.asarray(horizontal, dtype=float))
    assert_allclose(
        result.chord_length[k], geometry.chord, rtol=1e-14, atol=1e-12, err_msg=f"chord {where}"
    )
    assert_allclose(
        result.cable_length[k],
        states.length,
        rtol=0,
        atol=length_atol(robot),
        err_msg=f"L0 {where}",
    )
    assert_allclose(
        result.sag_length[k],
        states.length - geometry.chord,
        rtol=0,
        atol=length_atol(robot),
        err_msg=f"sag {where}",
    )
    # for a taut, nearly vertical cable fsolve cannot pin V down to 1e-6 N: the tolerance adds
    # the reference's own error bound (attainable residual through its inverse Jacobian)
    vertical_atol = FORCE_ATOL + float(np.max(states.vertical_error))
    assert_allclose(
        result.vertical_force[k],
        states.vertical,
        rtol=FORCE_RTOL,
        atol=vertical_atol,
        err_msg=f"V {where}",
    )
    assert_allclose(
        result.tension_anchor[k],
        states.tension_anchor,
        rtol=FORCE_RTOL,
        atol=vertical_atol,
        err_msg=f"anchor tension {where}",
    )
    assert_allclose(
        result.tension_effector[k],
        states.tension_effector,
        rtol=FORCE_RTOL,
        atol=FORCE_ATOL,
        err_msg=f"effector tension {where}",
    )
    assert_allclose(
        result.max_deflection[k],
        states.max_deflection,
        rtol=1e-9,
        atol=1e-9,
        err_msg=f"max deflection {where}",
    )
    return states


# -- decoupled (the paper's) -------------------------------------------------------------------
@pytest.mark.parametrize("method", TENSION_METHODS)
@RANDOM
@given(case=robot_and_poses(max_poses=4, elastic=None, massless=None))
def test_decoupled_matches_reference(method: str, case: tuple[Robot, np.ndarray]) -> None:
    robot, poses = case
    result = inverse_kinematics(
        robot, poses, cable_model="catenary", tension_method=method, statics="decoupled"
    )
    for k, pose in enumerate(poses):
        straight = ref.reference_tension(robot, pose, method)
        if straight.ambiguous or (method == "lp" and straight.tie_ambiguous):
            continue
        if straight.status != "ok":
            assert result.status[k] == straight.status, describe(robot, pose, method=method)
            continue
        horizontal = ref.decoupled_horizontal(robot, pose, straight.tensions)
        geometry = ref.pose_geometry(robot, pose)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            # a reference tension at tau_min = 0 may come out as -1e-14: that is H = 0 too
            slackness = (
                robot.weight_per_length * geometry.horizontal_distance / np.maximum(horizontal, 0.0)
            )
        if np.any(slackness > 10):
            # a heavy cable left with (almost) no tension, e.g. tau_min ~ 0: its catenary is
            # more than ~15 times its span, up to astronomically long or undefined (H = 0);
            # the contract does not say what the decoupled model reports there ("not_converged"
            # is a fair answer), so such rows are not compared
            assert result.status[k] in ("ok", "not_converged"), describe(robot, pose)
            continue
        assert result.status[k] == "ok", describe(robot, pose, method=method)
        if method == "lp" and not straight.unique:
            # the tie-break decides the tensions: checked in test_tension; here only the
            # consequences of the core's own choice
            horizontal = result.horizontal_tension[k]
        else:
            assert_allclose(
                result.horizontal_tension[k],
                horizontal,
                rtol=1e-12,
                atol=FORCE_ATOL,
                err_msg=describe(robot, pose, method=method),
            )
        states = check_cable_states(robot, pose, result, k, horizontal=horizontal)
        # the vertical balance is approximate in the paper's model: the residual is reported
        assert_allclose(
            result.residual_force[k],
            states.residual_force,
            rtol=1e-9,
            atol=FORCE_ATOL,
            err_msg=describe(robot, pose, method=method),
        )


def test_decoupled_paper_preset_by_hand() -> None:
    robot = presets.paper()
    poses = paper_poses(30, seed=11)
    result = inverse_kinematics(robot, poses, tension_method="min_norm")
    straight = distribute(robot, poses, method="min_norm")
    assert result.status.tolist() == straight.status.tolist()
    for k, pose in enumerate(poses):
        if result.status[k] != "ok":
            continue
        check_cable_states(
            robot,
            pose,
            result,
            k,
            horizontal=ref.decoupled_horizontal(robot, pose, straight.tensions[k]),
        )
        # an inextensible cable that sags is longer than its chord
        assert np.all(result.sag_length[k] > 0)


def test_elastic_sag_can_be_negative_under_high_tension() -> None:
    robot = presets.paper_elastic().with_changes(
        end_effector_mass=2000.0, tension_limits=(80.0, 60000.0)
    )
    result = inverse_kinematics(robot, [0.0, 0.0, 0.5], tension_method="min_norm")
    assert result.status.tolist() == ["ok"]
    assert np.all(result.sag_length[0] < 0)  # stretch beats sag at ~7 kN on 2.5 MN rope
    check_cable_states(robot, np.array([0.0, 0.0, 0.5]), result, 0)


# -- straight model ----------------------------------------------------------------------------
@pytest.mark.parametrize("method", TENSION_METHODS)
@RANDOM
@given(case=robot_and_poses(max_poses=6))
def test_straight_model_is_the_chord(method: str, case: tuple[Robot, np.ndarray]) -> None:
    robot, poses = case
    result = inverse_kinematics(robot, poses, cable_model="straight", tension_method=method)
    straight = distribute(robot, poses, method=method)
    assert result.status.tolist() == straight.status.tolist()
    for k, pose in enumerate(poses):
        if result.status[k] != "ok":
            continue
        geometry = ref.pose_geometry(robot, pose)
        tensions = straight.tensions[k]
        assert_allclose(result.cable_length[k], geometry.chord, rtol=0, atol=1e-12)
        assert_allclose(result.sag_length[k], 0.0, rtol=0, atol=1e-12)
        assert_allclose(result.max_deflection[k], 0.0, rtol=0, atol=1e-12)
        assert_allclose(result.tension_anchor[k], tensions, rtol=1e-12, atol=1e-9)
        assert_allclose(result.tension_effector[k], tensions, rtol=1e-12, atol=1e-9)
        assert_allclose(
            result.horizontal_tension[k],
            tensions * geometry.horizontal_distance / geometry.chord,
            rtol=1e-12,
            atol=1e-9,
        )
        assert_allclose(
            result.vertical_force[k],
            tensions * geometry.height / geometry.chord,
            rtol=1e-12,
            atol=1e-9,
        )
        assert result.residual_force[k] <= equilibrium_tolerance(robot), describe(robot, pose)


# -- coupled (exact statics) -------------------------------------------------------------------
def check_coupled_row(
    robot: Robot, pose: np.ndarray, result, k: int, method: str, straight: ref.TensionReference
) -> None:
    where = describe(robot, pose, method=method)
    lo, hi = robot.tension_limits
    tensions = straight.tensions
    if straight.status != "ok":
        # start SLSQP from the least-squares tensions, clipped into the limits
        geometry = ref.pose_geometry(robot, pose)
        tensions = np.clip(np.linalg.pinv(geometry.structure) @ -robot.wrench, lo, hi)
    start = ref.decoupled_horizontal(robot, pose, tensions)
    expected = ref.coupled_reference(robot, pose, method, start)
    if result.status[k] != "ok":
        # the core gave up: that is only right if the reference finds no solution either
        assert not expected.success, (
            f"core status {result.status[k]!r} but SLSQP found a coupled solution "
            f"(objective {expected.objective!r}, effector tensions "
            f"{expected.tension_effector.tolist()!r}) for {where}"
        )
        return
    # 1. each cable is a catenary through A_i and P at the reported H (independent fsolve)
    states = check_cable_states(robot, pose, result, k)
    # 2. P is in equilibrium, to 1e-9 N (1 + |W|), by the core's account and by the reference's
    assert result.residual_force[k] <= equilibrium_tolerance(robot), where
    assert states.residual_force <= equilibrium_tolerance(robot), where
    # 3. the catenary tension limits hold along every cable
    for i in range(robot.n_cables):
        smallest, largest = ref.tension_extremes(
            float(result.horizontal_tension[k, i]),
            float(result.vertical_force[k, i]),
            float(result.cable_length[k, i]),
            float(robot.weight_per_length[i]),
        )
        assert smallest >= lo - 1e-9 * (1 + hi), (i, smallest, where)
        assert largest <= hi + 1e-9 * (1 + hi), (i, largest, where)
    # 4. optimal. The coupled problem is not convex and SLSQP is a local method, so:
    #    (a) the core is at least as good as SLSQP started from the straight solution;
    #    (b) SLSQP started from the core's own answer finds nothing better (a local optimum);
    #    (c) where both reach the same objective, the tensions agree.
    # SLSQP searches cables up to 1.5 chords long only (see reference.MAX_LENGTH_PER_CHORD).
    got = ref.coupled_objective(method, result.tension_effector[k], lo, hi)
    # SLSQP's objective is good to ~1e-9 relative (it is quadratic near the optimum). For lp a
    # point within 1e-6 relative of the least sum may be taken as a tie and broken by the least
    # norm: the same margin as the straight reference's tie_ambiguous
    objective_rtol = 1e-6 if method == "lp" else 1e-8
    # (a) holds on the core's branch. The core follows the solution that is continuous with the
    # straight model (docs/physics.md); where SLSQP's optimum lets some cable hang clearly
    # slacker than any of the core's (L0/chord larger by over 1 %), e.g. a loop 1.5 chords long
    # that brings a tension nearer the middle of its range for closed_form, it is another local
    # optimum on a slack branch the core does not seek, and only (b) applies.
    core_slack = float(np.max(result.cable_length[k] / result.chord_length[k]))
    other_branch = (
        expected.success
        and float(np.max(expected.length / result.chord_length[k])) > 1.01 * core_slack
    )
    if expected.success and not other_branch:
        assert got <= expected.objective * (1 + objective_rtol) + 1e-9, (
            f"core objective {got!r} > SLSQP's {expected.objective!r} (SLSQP effector tensions "
            f"{expected.tension_effector.tolist()!r}, L0/chord "
            f"{(expected.length / result.chord_length[k]).tolist()!r}) for {where}"
        )
    if np.all(result.cable_length[k] <= ref.MAX_LENGTH_PER_CHORD * result.chord_length[k]):
        local = ref.coupled_reference(robot, pose, method, result.horizontal_tension[k])
        if local.success:
            assert local.objective >= got * (1 - objective_rtol) - 1e-9, (
                f"SLSQP from the core's answer improves {got!r} to {local.objective!r} "
                f"(effector tensions {local.tension_effector.tolist()!r}) for {where}"
            )
        if (
            expected.success
            and method != "lp"
            and abs(expected.objective - got) <= 1e-8 * (1 + got)
        ):
            # the tensions themselves: SLSQP stops ~1e-6 relative on this flat optimum
            # (observed 6e-7), so 1e-5 relative instead of 1e-6 N: the reference cannot do better
            assert_allclose(
                result.tension_effector[k],
                expected.tension_effector,
                rtol=1e-5,
                atol=FORCE_ATOL,
                err_msg=where,
            )


@pytest.mark.parametrize("method", TENSION_METHODS)
def test_coupled_paper_against_slsqp(method: str) -> None:
    robot = presets.paper()
    poses = np.vstack(
        [
            [[0.0, 0.0, 1.0], [1.0, 0.5, 1.0], [2.5, -1.0, 2.0], [-3.0, 2.0, 0.5]],
            paper_poses(4, seed=12),
        ]
    )
    result = inverse_kinematics(robot, poses, tension_method=method, statics="coupled")
    checked = 0
    for k, pose in enumerate(poses):
        straight = ref.reference_tension(robot, pose, method)
        if straight.status != "ok" or straight.details.get("margin", 1e9) < 0.05 * 2920:
            continue
        check_coupled_row(robot, pose, result, k, method, straight)
        checked += 1
    assert checked >= 4


@pytest.mark.parametrize("method", TENSION_METHODS)
@settings(
    max_examples=10,
    deadline=None,
    phases=[Phase.explicit, Phase.reuse, Phase.generate],
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(case=robot_and_poses(max_poses=2, min_cables=3, max_cables=5, elastic=None))
def test_coupled_random_robots_against_slsqp(method: str, case: tuple[Robot, np.ndarray]) -> None:
    robot, poses = case
    result = inverse_kinematics(robot, poses, tension_method=method, statics="coupled")
    lo, hi = robot.tension_limits
    for k, pose in enumerate(poses):
        straight = ref.reference_tension(robot, pose, method)
        if straight.ambiguous:
            continue
        margin = straight.details.get("margin")
        if method == "closed_form" or margin is None:
            margin = ref.feasibility_margin(
                ref.pose_geometry(robot, pose).structure, robot.wrench, lo, hi
            )
        # sag moves the feasible set by about the cables' weight: decide only clear cases
        weight = float(np.max(robot.weight_per_length * ref.pose_geometry(robot, pose).chord))
        clear = 2 * weight + 0.02 * (hi - lo)
        if straight.status == "invalid":
            assert result.status[k] == "invalid", describe(robot, pose)
        elif result.status[k] == "ok":
            # whatever the straight model says, an "ok" must be a true coupled equilibrium
            # within the limits (sag can make a few straight-infeasible poses feasible)
            check_coupled_row(robot, pose, result, k, method, straight)
        elif margin > clear and (method != "closed_form" or straight.status == "ok"):
            # a give-up where the straight model is clearly feasible: SLSQP must fail too
            check_coupled_row(robot, pose, result, k, method, straight)


@pytest.mark.parametrize("method", TENSION_METHODS)
def test_coupled_paper_centre_is_symmetric(method: str) -> None:
    result = inverse_kinematics(
        presets.paper(), [0.0, 0.0, 1.2], tension_method=method, statics="coupled"
    )
    assert result.status.tolist() == ["ok"]
    assert_allclose(
        result.tension_effector[0],
        np.full(4, result.tension_effector[0, 0]),
        rtol=0,
        atol=FORCE_ATOL,
    )
    assert_allclose(
        result.cable_length[0],
        np.full(4, result.cable_length[0, 0]),
        rtol=0,
        atol=LENGTH_ATOL_INEXTENSIBLE,
    )


# -- limiting cases ----------------------------------------------------------------------------
@pytest.mark.parametrize("density", [0.0, 1e-9])
@pytest.mark.parametrize("statics", STATICS)
@pytest.mark.parametrize("method", TENSION_METHODS)
def test_weightless_cables_give_chord_and_straight_tensions(
    density: float, statics: str, method: str
) -> None:
    robot = presets.paper().with_changes(cable=Cable(linear_density=density))
    poses = np.vstack([[[0.0, 0.0, 1.0], [1.0, 0.5, 1.0]], paper_poses(10, seed=13)])
    sagging = inverse_kinematics(robot, poses, tension_method=method, statics=statics)
    straight = inverse_kinematics(robot, poses, cable_model="straight", tension_method=method)
    assert sagging.status.tolist() == straight.status.tolist()
    ok = straight.status == "ok"
    assert np.sum(ok) >= 5
    assert_allclose(
        sagging.cable_length[ok], straight.chord_length[ok], rtol=0, atol=LENGTH_ATOL_INEXTENSIBLE
    )
    # the cable's own weight w L0 ~ 1e-7 N at 1e-9 kg/m: within the 1e-6 N tolerance
    for name in ("tension_effector", "tension_anchor", "horizontal_tension"):
        assert_allclose(
            getattr(sagging, name)[ok],
            getattr(straight, name)[ok],
            rtol=0,
            atol=FORCE_ATOL,
            err_msg=f"{name} {method} {statics} rho={density}",
        )
    # a shallow cable deflects w cos(theta) L^2 / (8 T) <= w L^2 / (8 T): < 3e-10 m here
    w = robot.weight_per_length[0]
    bound = float(np.max(w * straight.chord_length[ok] ** 2 / (8 * straight.tension_effector[ok])))
    assert np.all(sagging.max_deflection[ok] >= 0)
    assert_allclose(sagging.max_deflection[ok], 0.0, rtol=0, atol=1e-9 + bound)


@pytest.mark.parametrize("method", TENSION_METHODS)
def test_coupled_tends_to_decoupled_as_density_vanishes(method: str) -> None:
    poses = np.array([[0.5, -0.7, 1.0], [2.0, 1.0, 2.2], [-1.5, -2.5, 0.6]])
    gaps = []
    for density in (0.24, 0.024, 0.0024):
        robot = presets.paper().with_changes(cable=Cable(linear_density=density))
        coupled = inverse_kinematics(robot, poses, tension_method=method, statics="coupled")
        decoupled = inverse_kinematics(robot, poses, tension_method=method, statics="decoupled")
        assert coupled.status.tolist() == decoupled.status.tolist() == ["ok"] * 3
        gaps.append(float(np.max(np.abs(coupled.tension_effector - decoupled.tension_effector))))
        assert np.all(coupled.residual_force <= equilibrium_tolerance(robot))
    # the difference is caused by the cables' weight: it shrinks (about linearly) with rho
    assert gaps[1] < 0.2 * gaps[0] + FORCE_ATOL and gaps[2] < 0.2 * gaps[1] + FORCE_ATOL, gaps


@pytest.mark.parametrize("statics", STATICS)
def test_infinite_stiffness_gives_the_inextensible_result(statics: str) -> None:
    poses = paper_poses(20, seed=14)
    rigid = inverse_kinematics(presets.paper(), poses, statics=statics, tension_method="min_norm")
    stiff_robot = presets.paper().with_changes(
        cable=Cable(linear_density=0.24, axial_stiffness=1e15)
    )
    stiff = inverse_kinematics(stiff_robot, poses, statics=statics, tension_method="min_norm")
    assert rigid.status.tolist() == stiff.status.tolist()
    ok = rigid.status == "ok"
    # strain T / EA <= 3e-12: lengths differ by < 2e-11 m
    assert_allclose(
        stiff.cable_length[ok], rigid.cable_length[ok], rtol=0, atol=LENGTH_ATOL_ELASTIC
    )
    assert_allclose(stiff.tension_effector[ok], rigid.tension_effector[ok], rtol=0, atol=FORCE_ATOL)


# -- shapes, statuses, arguments ---------------------------------------------------------------
@pytest.mark.parametrize("statics", STATICS)
@pytest.mark.parametrize("cable_model", CABLE_MODELS)
def test_single_pose_equals_row_of_batch(cable_model: str, statics: str) -> None:
    robot = presets.paper_elastic()
    poses = paper_poses(8, seed=15)
    batch = inverse_kinematics(robot, poses, cable_model=cable_model, statics=statics)
    for k, pose in enumerate(poses):
        single = inverse_kinematics(robot, pose, cable_model=cable_model, statics=statics)
        assert single.status.tolist() == [batch.status[k]]
        for name in PER_CABLE:
            assert getattr(single, name).shape == (1, 4)
            assert_allclose(
                getattr(single, name)[0],
                getattr(batch, name)[k],
                rtol=1e-12,
                atol=1e-12,
                equal_nan=True,
                err_msg=name,
            )


@pytest.mark.parametrize("tension_method", TENSION_METHODS)
@pytest.mark.parametrize("statics", STATICS)
def test_a_batch_solved_in_blocks_equals_one_block(
    statics: str, tension_method: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cdpr import statics as module

    robot = presets.paper_elastic()
    poses = np.vstack([paper_poses(9, seed=16), [[math.nan, 0.0, 1.0], [4.0, 4.0, 4.0]]])
    whole = inverse_kinematics(robot, poses, statics=statics, tension_method=tension_method)
    monkeypatch.setattr(module, "CHUNK_POSES", 4)  # blocks of 4, 4 and 3 poses
    blocks = inverse_kinematics(robot, poses, statics=statics, tension_method=tension_method)
    for field in dataclasses.fields(whole):
        expected, got = getattr(whole, field.name), getattr(blocks, field.name)
        assert got.shape == expected.shape, field.name
        if expected.dtype.kind == "f":
            np.testing.assert_array_equal(got, expected, err_msg=field.name)
        else:
            assert got.tolist() == expected.tolist(), field.name


@pytest.mark.parametrize("statics", STATICS)
@pytest.mark.parametrize("cable_model", CABLE_MODELS)
def test_bad_poses_are_a_status_and_rows_are_nan(cable_model: str, statics: str) -> None:
    robot = presets.paper()
    poses = np.array(
        [[0.0, 0.0, 1.0], [math.nan, 0.0, 1.0], [4.0, 4.0, 4.0], [0.0, 0.0, 3.95], [-4.0, 4.0, 4.0]]
    )
    result = inverse_kinematics(robot, poses, cable_model=cable_model, statics=statics)
    assert result.status[0] == "ok"
    assert result.status[1] == "invalid"
    assert result.status[2] == "invalid"
    assert result.status[3] == "infeasible"  # just under the anchors' plane: far too steep
    assert result.status[4] == "invalid"
    assert result.poses.shape == (5, 3)
    assert result.residual_force.shape == (5,)
    for name in PER_CABLE:
        values = getattr(result, name)
        assert values.shape == (5, 4), name
        assert np.all(np.isfinite(values[0])), name
        assert np.all(np.isnan(values[1:])), name
    assert np.all(np.isnan(result.residual_force[1:]))


def test_to_columns_is_json_ready() -> None:
    poses = np.array([[0.0, 0.0, 1.0], [math.nan, 0.0, 1.0], [0.5, 0.5, 2.0]])
    result = inverse_kinematics(presets.paper(), poses)
    columns = result.to_columns()
    text = json.dumps(columns, allow_nan=False)  # NaN must have become None
    again = json.loads(text)
    assert again["status"] == ["ok", "invalid", "ok"]
    for name in (*PER_CABLE, "residual_force", "poses"):
        assert name in again, name
        assert len(again[name]) == 3, name
    assert again["cable_length"][1] in (None, [None] * 4)
    assert_allclose(
        np.array(again["cable_length"][0], dtype=float), result.cable_length[0], rtol=0, atol=0
    )


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"cable_model": "elastic"}, "cable_model"),
        ({"cable_model": ""}, "cable_model"),
        ({"tension_method": "simplex"}, "tension_method"),
        ({"statics": "exact"}, "statics"),
    ],
)
def test_unknown_choices_are_value_errors_naming_the_argument(
    kwargs: dict[str, str], name: str
) -> None:
    with pytest.raises(ValueError, match=name):
        inverse_kinematics(presets.paper(), [0.0, 0.0, 1.0], **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("poses", [[0.0, 1.0], np.zeros((2, 4)), np.zeros((1, 2, 3))])
def test_malformed_poses_name_the_argument(poses: object) -> None:
    with pytest.raises(ValueError, match="poses"):
        inverse_kinematics(presets.paper(), poses)  # type: ignore[arg-type]


def test_choice_tuples() -> None:
    assert CABLE_MODELS == ("straight", "catenary")
    assert STATICS == ("decoupled", "coupled")


@pytest.mark.parametrize("statics", STATICS)
def test_weightless_elastic_cables_are_stretched_straight_cables(statics: str) -> None:
    # rho = 0 but EA finite: no sag, but L0 is still the unstrained length chord / (1 + T / EA)
    robot = presets.paper().with_changes(cable=Cable(linear_density=0.0, axial_stiffness=2.5e6))
    poses = np.array([[0.0, 0.0, 1.0], [1.0, 0.5, 1.0], [-2.0, 1.5, 2.0]])
    result = inverse_kinematics(robot, poses, tension_method="min_norm", statics=statics)
    straight = distribute(robot, poses, method="min_norm")
    assert result.status.tolist() == ["ok"] * 3
    chord = result.chord_length
    expected = chord / (1.0 + straight.tensions / 2.5e6)
    assert_allclose(result.cable_length, expected, rtol=0, atol=LENGTH_ATOL_ELASTIC)
    assert np.all(result.sag_length < 0)


# -- geometry (the contract's cdpr.geometry) ---------------------------------------------------
@settings(max_examples=20, deadline=None)
@given(case=robot_and_poses(max_poses=6))
def test_cable_geometry_matches_reference(case: tuple[Robot, np.ndarray]) -> None:
    from cdpr.geometry import as_poses, cable_geometry

    robot, poses = case
    assert_allclose(as_poses(poses), poses, rtol=0, atol=0)
    assert as_poses(poses[0]).shape == (1, 3)
    geometry = cable_geometry(robot, poses)
    n, m = len(poses), robot.n_cables
    assert geometry.vectors.shape == (n, m, 3)
    assert geometry.unit.shape == (n, m, 3)
    assert geometry.horizontal_unit.shape == (n, m, 3)
    assert geometry.valid.shape == (n,)
    for k, pose in enumerate(poses):
        expected = ref.pose_geometry(robot, pose)
        assert_allclose(geometry.vectors[k], expected.vectors, rtol=0, atol=1e-14)
        assert_allclose(geometry.chord_length[k], expected.chord, rtol=1e-15, atol=1e-15)
        assert_allclose(geometry.unit[k], expected.structure.T, rtol=1e-14, atol=1e-15)
        assert_allclose(
            geometry.horizontal_distance[k], expected.horizontal_distance, rtol=1e-15, atol=1e-15
        )
        assert_allclose(geometry.height[k], expected.height, rtol=0, atol=1e-15)
        assert_allclose(
            geometry.horizontal_unit[k], expected.horizontal_unit, rtol=1e-14, atol=1e-15
        )
        assert bool(geometry.valid[k])


def test_cable_geometry_of_bad_poses() -> None:
    from cdpr.geometry import as_poses, cable_geometry

    robot = presets.paper()
    poses = as_poses([[math.nan, 0, 1], [4.0, 4.0, 4.0], [4.0, 4.0, 2.0]])
    geometry = cable_geometry(robot, poses)
    assert geometry.valid.tolist() == [False, False, True]
    # straight below anchor 1: d = 0 and the horizontal unit vector is zero there
    assert geometry.horizontal_distance[2, 0] == 0.0
    assert_allclose(geometry.horizontal_unit[2, 0], [0.0, 0.0, 0.0], rtol=0, atol=0)
    with pytest.raises(ValueError, match="poses"):
        as_poses([1.0, 2.0])


# -- regressions found by the random tests (deterministic) -------------------------------------
ANCHOR_BELOW_POSE = {
    "name": "random",
    "anchors": [
        [4.1952125527665185, -9.597939866611785, 4.4848676688599705],
        [9.63954525547007, 3.8395847249775303, 12.798242528710992],
        [-5.223496152452382, 4.258425775496466, 11.904704236549929],
        [-10.468478705159459, -1.3158495730426707, 3.5756139743116053],
    ],
    "cable": {"linear_density": 0.7843349887586126, "axial_stiffness": None, "diameter": None},
    "cable_overrides": None,
    "tension_limits": [12.26953858163298, 1330.4012858039323],
    "end_effector_mass": 38.403437528100085,
    "external_force": [-28.45296844467202, -2.83333309136691e-216, -22.377736141825086],
    "gravity": 9.80665,
    "workspace_box": {
        "min": [-3.5538022161870915, -3.5538022161870915, 0.0],
        "max": [3.5538022161870915, 3.5538022161870915, 4.442252770233864],
    },
}


@pytest.mark.parametrize("method", TENSION_METHODS)
@pytest.mark.parametrize(
    "pose",
    [
        [2.3954236349228797, -3.2328634826371827, 4.1912717809227615],
        [-0.634190293241196, -0.7721513187377473, 4.434376095247302],
    ],
)
def test_regression_coupled_with_an_anchor_below_the_effector(
    method: str, pose: list[float]
) -> None:
    # anchor 4 is below P here (h < 0); SLSQP finds coupled solutions with every tension far
    # inside [12.3, 1330.4] N and residual ~1e-12 N, so "not_converged" is wrong
    robot = Robot.from_dict(ANCHOR_BELOW_POSE)
    point = np.array(pose)
    straight = ref.reference_tension(robot, point, method)
    assert straight.status == "ok"
    result = inverse_kinematics(robot, point, tension_method=method, statics="coupled")
    check_coupled_row(robot, point, result, 0, method, straight)


FIVE_CABLES_LOW_TAU_MIN = {
    "name": "random",
    "anchors": [
        [1.626652097473655, -1.7245664779627434, 2.3066017458035146],
        [1.8829128612859027, 3.655780298340981, 1.0698461378293236],
        [-3.973286337367121, 3.803410167644694, 4.154259962999762],
        [-4.807803263875254, -0.6235132041999256, 0.6048340630535641],
        [-0.9464014016728987, -3.544731207218491, 4.13317086778353],
    ],
    "cable": {"linear_density": 0.7443381391317827, "axial_stiffness": None, "diameter": None},
    "cable_overrides": None,
    "tension_limits": [0.00011466858521966146, 3057.739629102323],
    "end_effector_mass": 116.92941546773002,
    "external_force": [0.0, 0.0, 0.0],
    "gravity": 9.80665,
    "workspace_box": {
        "min": [-1.4675582411348227, -1.4675582411348227, 0.0],
        "max": [1.4675582411348227, 1.4675582411348227, 1.8344478014185281],
    },
}


@pytest.mark.parametrize(
    "pose",
    [
        [-0.38800877612143814, 1.333860172151819, 0.0],
        [-1.243585208831143, 0.31327591532090315, 0.9172239007092641],
    ],
)
def test_regression_coupled_min_norm_five_cables(pose: list[float]) -> None:
    # SLSQP finds coupled solutions (effector tensions 25 to 990 N within [1e-4, 3058] N,
    # residual ~1e-12 N), so "infeasible" is wrong
    robot = Robot.from_dict(FIVE_CABLES_LOW_TAU_MIN)
    point = np.array(pose)
    straight = ref.reference_tension(robot, point, "min_norm")
    assert straight.status == "ok"
    result = inverse_kinematics(robot, point, tension_method="min_norm", statics="coupled")
    check_coupled_row(robot, point, result, 0, "min_norm", straight)


M3_LOOPED_CABLE = {
    "name": "random",
    "anchors": [
        [-2.05172934319258, -3.806132856784833, 1.442587505491207],
        [3.411334691620987, -1.784739650969617, 2.0086968126273983],
        [0.2016383085151898, 2.190751102398475, 1.4890631029114596],
    ],
    "cable": {"linear_density": 0.5, "axial_stiffness": None, "diameter": None},
    "cable_overrides": [
        {
            "linear_density": 0.08093570249288687,
            "axial_stiffness": 32534910.633867662,
            "diameter": None,
        },
        None,
        None,
    ],
    "tension_limits": [9.222129340393108e-36, 1245.9138820430783],
    "end_effector_mass": 80.0,
    "external_force": [0.0, 0.0, 0.0],
    "gravity": 9.80665,
    "workspace_box": None,
}


def test_regression_coupled_ok_must_be_in_equilibrium() -> None:
    # the straight model is infeasible by 666 N here (m = 3); the core answered "ok" with cable 2
    # hanging 2.4 chords long, anchor tensions clipped at tau_max, and a residual force of 306 N
    robot = Robot.from_dict(M3_LOOPED_CABLE)
    pose = np.array([-0.8799999999999997, -0.69782372989977, 0.7952057476832146])
    result = inverse_kinematics(robot, pose, tension_method="lp", statics="coupled")
    if result.status[0] == "ok":
        assert result.residual_force[0] <= equilibrium_tolerance(robot), result.residual_force
    straight = ref.reference_tension(robot, pose, "lp")
    check_coupled_row(robot, pose, result, 0, "lp", straight)


LOCAL_LP_OPTIMUM = {
    "name": "random",
    "anchors": [
        [-2.010214497078573, -3.765028024751544, 1.2790945343381415],
        [4.1173090890073345, -1.0549378914000804, 1.5169439287389912],
        [0.1961350775621514, 4.828712706260065, 1.5],
        [-2.2538786696276447, 1.5182048422665098, 2.2714300225179387],
    ],
    "cable": {
        "linear_density": 0.3264149664887707,
        "axial_stiffness": 899928.1003691922,
        "diameter": None,
    },
    "cable_overrides": [
        None,
        None,
        {"linear_density": 0.518305054604519, "axial_stiffness": None, "diameter": None},
        {"linear_density": 0.9586007219670173, "axial_stiffness": None, "diameter": None},
    ],
    "tension_limits": [4.309075474182706, 322.3633769953159],
    "end_effector_mass": 6.974977267905565,
    "external_force": [-13.584659517352279, -7.093350003937721, -9.558342879217504],
    "gravity": 9.80665,
    "workspace_box": {
        "min": [-1.2000000000000002, -1.2000000000000002, 0.0],
        "max": [1.2000000000000002, 1.2000000000000002, 1.5],
    },
}


def test_regression_coupled_lp_is_the_least_sum() -> None:
    # the core returned a least sum of effector tensions of 281.89 N; SLSQP (cables up to 1.5
    # chords) finds 270.07 N with cable 1 hanging 1.17 chords long, all limits and the exact
    # equilibrium satisfied: the core's answer is only a local optimum
    robot = Robot.from_dict(LOCAL_LP_OPTIMUM)
    pose = np.array([-1.2000000000000002, 1.1373584575713815, 1.0273704651258189])
    straight = ref.reference_tension(robot, pose, "lp")
    result = inverse_kinematics(robot, pose, tension_method="lp", statics="coupled")
    check_coupled_row(robot, pose, result, 0, "lp", straight)


# found by test_coupled_random_robots_against_slsqp: lp stops at a local optimum (485.48 N vs
# SLSQP's 476.07 N); min_norm says "not_converged" and closed_form "infeasible" although SLSQP
# finds a verified coupled equilibrium within the limits
COUPLED_GIVE_UPS = [
    (
        "lp",
        {
            "name": "random",
            "anchors": [
                [-4.072544164288282, -5.853913519747232, 12.272416635062918],
                [12.79980145294313, -8.90477054971647, 2.2465539134821464],
                [8.87132651964421, 12.7517286876404, 7.098490375630918],
                [-6.962463623610008, 13.968967456820062, 9.625699224738552],
            ],
            "cable": {
                "linear_density": 0.8621022555242795,
                "axial_stiffness": None,
                "diameter": None,
            },
            "cable_overrides": [
                None,
                {"linear_density": 0.3367785422787189, "axial_stiffness": None, "diameter": None},
                {"linear_density": 0.42520668600838807, "axial_stiffness": None, "diameter": None},
                {"linear_density": 0.12726097443850895, "axial_stiffness": None, "diameter": None},
            ],
            "tension_limits": [20.30260472875461, 608.5599643281339],
            "end_effector_mass": 15.313896401902175,
            "external_force": [3.9051771984051964e-156, -27.84979505055924, 14.516743592548588],
            "gravity": 9.80665,
            "workspace_box": {
                "min": [-3.2726444360167783, -3.2726444360167783, 0.0],
                "max": [3.2726444360167783, 3.2726444360167783, 4.090805545020973],
            },
        },
        [2.6590300461722625, 2.9905030187491897, 2.0454027725104864],
    ),
    (
        "min_norm",
        {
            "name": "random",
            "anchors": [
                [1.1454468516634224, -14.313354642489237, 1.2000000000000002],
                [7.135350163821809, -2.759694440118921, 11.431457924808432],
                [2.9906599919327888, 4.894765732234525, 6.686432253910536],
                [-6.206023487609866, 4.386943408711202, 1.5487758447600275],
                [-12.306192375681047, -2.0391199444049075, 2.0],
            ],
            "cable": {"linear_density": 0.99999, "axial_stiffness": None, "diameter": None},
            "cable_overrides": [
                {
                    "linear_density": 0.8266265719927948,
                    "axial_stiffness": 100000000.0,
                    "diameter": None,
                },
                {
                    "linear_density": 0.02843444116672869,
                    "axial_stiffness": 595742.1982487028,
                    "diameter": None,
                },
                {"linear_density": 0.2, "axial_stiffness": None, "diameter": None},
                None,
                None,
            ],
            "tension_limits": [3.0008277411597896e-306, 1618.3702287562016],
            "end_effector_mass": 137.5231967386248,
            "external_force": [0.0, 0.0, 0.0],
            "gravity": 9.80665,
            "workspace_box": {"min": [-3.2, -3.2, 0.0], "max": [3.2, 3.2, 4.0]},
        },
        [-1.4481517711745782, -1.9660919772134675, 2.0],
    ),
    (
        "closed_form",
        {
            "name": "random",
            "anchors": [
                [7.214566720347342, 7.776533165422646, 1.6711823630780729],
                [-10.278783477827083, 1.417775497108276, 6.133074788247197],
                [-2.5654353060186788, -11.574224755616882, 3.2407865141457277],
                [5.284524257177309, -1.1713186317982676, 4.811971658351117],
            ],
            "cable": {
                "linear_density": 0.5,
                "axial_stiffness": 101770817.11334458,
                "diameter": None,
            },
            "cable_overrides": None,
            "tension_limits": [0.0, 4168.799266691229],
            "end_effector_mass": 108.9890880621794,
            "external_force": [0.0, 0.0, 0.0],
            "gravity": 9.80665,
            "workspace_box": {
                "min": [-2.4107624902907805, -2.4107624902907805, 0.0],
                "max": [2.4107624902907805, 2.4107624902907805, 3.0134531128634756],
            },
        },
        [-0.6999712674444443, 1.2805374783754004, 3.013453112863476e-10],
    ),
]


@pytest.mark.parametrize(("method", "robot_dict", "pose"), COUPLED_GIVE_UPS)
def test_regression_coupled_random_cases(method: str, robot_dict: dict, pose: list[float]) -> None:
    robot = Robot.from_dict(robot_dict)
    point = np.array(pose)
    straight = ref.reference_tension(robot, point, method)
    result = inverse_kinematics(robot, point, tension_method=method, statics="coupled")
    check_coupled_row(robot, point, result, 0, method, straight)
