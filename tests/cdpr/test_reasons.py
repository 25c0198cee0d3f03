"""cdpr.reasons: why a pose is not ok, the floor, the hints, and the sag split."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr import presets
from cdpr.forward import forward_kinematics
from cdpr.reasons import fk_reasons, ik_reasons, lowest_points, split_sag, unit_hints
from cdpr.robot import Cable, Robot
from cdpr.statics import cable_curves, inverse_kinematics

RIG = Robot(
    name="rig",
    anchors=[[10, 7.5, 10], [-10, 7.5, 10], [-10, -7.5, 10], [10, -7.5, 10]],
    cable=Cable(0.3, 8e6),
    tension_limits=[100, 5000],
    end_effector_mass=15,
    workspace_box=([-9, -6.5, 0.5], [9, 6.5, 9]),
)


def test_every_status_gets_a_reason() -> None:
    paper = presets.paper()
    poses = [
        [0, 0, 1],
        [0, 0, 8],
        [9, 0, 1],
        [0, 0, -1],
        [np.nan, 0, 1],
        [4, 4, 4],
        [3.4, 3.4, 0.3],
    ]
    result, reason = ik_reasons(paper, inverse_kinematics(paper, poses))
    assert result.status.tolist()[:6] == [
        "ok",
        "infeasible",
        "infeasible",
        "infeasible",
        "invalid",
        "invalid",
    ]
    assert reason.tolist()[:6] == [
        None,
        "outside_frame",
        "outside_frame",
        "below_floor",
        "not_finite",
        "on_anchor",
    ]
    assert reason[6] in ("tension_infeasible", None)


def test_a_cable_below_the_floor_makes_the_pose_infeasible() -> None:
    slack = RIG.with_changes(tension_limits=[10.0, 5000.0])
    for statics in ("decoupled", "coupled"):
        solved = inverse_kinematics(slack, [[-9, 6, 2], [0, 0, 5]], statics=statics)
        assert solved.status.tolist() == ["ok", "ok"]
        # The closed form of the lowest point agrees with the drawn cables.
        drawn = np.nanmin(cable_curves(slack, solved, 2001)[..., 2], axis=2)
        np.testing.assert_allclose(lowest_points(slack, solved), drawn, atol=1e-3)
        assert np.min(drawn[0]) < -5
        result, reason = ik_reasons(slack, solved)
        assert result.status.tolist() == ["infeasible", "ok"]
        assert reason.tolist() == ["cable_below_floor", None]
        assert np.all(np.isnan(result.cable_length[0])) and np.all(result.ok[1:])


def test_a_batch_in_mm_gets_a_hint() -> None:
    poses = np.array([[0, 0, 8000]] * 37 + [[0, 0, 5]] * 3, dtype=float)
    result, reason = ik_reasons(RIG, inverse_kinematics(RIG, poses))
    (hint,) = unit_hints(RIG, result.poses, reason)
    assert hint.startswith("37 of 40 poses are outside the frame") and "in mm?" in hint
    assert not any("outside" in hint for hint in unit_hints(RIG, poses[37:], reason[37:]))


def test_a_batch_under_the_tension_floor_gets_a_hint() -> None:
    poses = np.array([[0, 0, z] for z in (1.0, 2.0, 3.0, 4.0, 8.0)])
    result, reason = ik_reasons(RIG, inverse_kinematics(RIG, poses))
    assert reason.tolist() == ["tension_infeasible"] * 4 + [None]
    (hint,) = unit_hints(RIG, result.poses, reason)
    assert hint.startswith("4 of 5 poses are inside the frame but have no tensions")
    assert "every solved one is higher (z >= 8 m)" in hint


def test_fk_of_lengths_in_mm_says_so() -> None:
    paper = presets.paper()
    ik = inverse_kinematics(paper, [[0, 0, 1]])
    lengths = np.vstack([ik.cable_length, ik.cable_length * 1000, ik.cable_length * 1000])
    fk = forward_kinematics(paper, lengths)
    reason, hints = fk_reasons(paper, fk)
    assert reason.tolist() == [None, "below_floor", "below_floor"]
    assert any("in mm?" in hint for hint in hints)
    assert any("below the floor" in hint for hint in hints)
    short = forward_kinematics(paper, [[1.0, 1.0, 1.0, 1.0]])
    reason, hints = fk_reasons(paper, short)
    assert reason.tolist() == ["lengths_cannot_reach"] and "cannot reach" in hints[0]


@pytest.mark.parametrize("statics", ["decoupled", "coupled"])
def test_stretch_and_curve_add_up_to_the_length_change(statics: str) -> None:
    elastic = presets.paper_elastic()
    result = inverse_kinematics(elastic, [[0, 0, 1], [1, 1, 2], [-2, 1, 0.5]], statics=statics)
    stretch, curve = split_sag(elastic, result)
    np.testing.assert_allclose(curve - stretch, result.sag_length, rtol=0, atol=1e-12)
    assert np.all(stretch > 0) and np.all(curve > 0)
    # e = integral of T / EA over the unstrained length, by quadrature along each cable.
    w = elastic.weight_per_length[0]
    s = np.linspace(0.0, 1.0, 20001)
    H, V, L0 = result.horizontal_tension, result.vertical_force, result.cable_length
    tension = np.sqrt(H[..., None] ** 2 + (V[..., None] - w * L0[..., None] * s) ** 2)
    quadrature = np.trapezoid(tension, s, axis=-1) * L0 / 2.5e6
    np.testing.assert_allclose(stretch, quadrature, rtol=1e-8)
    inextensible = presets.paper()
    stretch, curve = split_sag(inextensible, inverse_kinematics(inextensible, [[0, 0, 1]]))
    assert np.all(stretch == 0) and np.all(curve > 0)


def test_coupled_statics_never_raise_singular_matrix() -> None:
    # A nearly slack robot: the interior-minimum search met a singular system at this pose,
    # and LinAlgError('Singular matrix') ended the whole batch (issue 24).
    slack = RIG.with_changes(tension_limits=[1.0, 5000.0])
    result = inverse_kinematics(slack, [[0, -7, 0.5], [0, 0, 5]], statics="coupled")
    assert set(result.status.tolist()) <= {"ok", "infeasible", "not_converged"}
    assert np.all(result.residual_force[result.ok] < 1e-6)


def test_a_declared_floor_makes_poses_below_it_infeasible_with_a_hint() -> None:
    paper = presets.paper()
    poses = [[0, 0, 0.3], [0, 0, 1]]
    # Without a `floor` both solve: the derived floor is z = 0.
    result, reason = ik_reasons(paper, inverse_kinematics(paper, poses))
    assert result.status.tolist() == ["ok", "ok"] and reason.tolist() == [None, None]
    floored = paper.with_changes(floor=0.5)
    result, reason = ik_reasons(floored, inverse_kinematics(floored, poses))
    assert result.status.tolist() == ["infeasible", "ok"]
    assert reason.tolist() == ["below_floor", None]
    assert np.all(np.isnan(result.cable_length[0])) and np.all(np.isfinite(result.cable_length[1]))
    (hint,) = unit_hints(floored, result.poses, reason)
    assert hint.startswith("1 of 2 poses are below the floor (z = 0.5 m, the robot's `floor`)")


def test_the_declared_floor_decides_where_a_cable_lies_on_the_ground() -> None:
    slack = RIG.with_changes(tension_limits=[10.0, 5000.0], workspace_box=None)
    solved = inverse_kinematics(slack, [[-9, 6, 2]])
    deepest = float(np.min(lowest_points(slack, solved)))
    assert deepest < -5
    # The derived floor (z = 0): the cable lies on the ground.
    assert ik_reasons(slack, solved)[1].tolist() == ["cable_below_floor"]
    # A floor below the cable's lowest point (a rig over a pit): it hangs free.
    pit = slack.with_changes(floor=deepest - 1)
    result, reason = ik_reasons(pit, solved)
    assert result.status.tolist() == ["ok"] and reason.tolist() == [None]
    shallow = slack.with_changes(floor=deepest + 1)
    assert ik_reasons(shallow, solved)[1].tolist() == ["cable_below_floor"]
