"""cdpr.trajectory: path geometry, timing and evaluation against the exact solution."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr import presets
from cdpr.positioning import positioning_error
from cdpr.statics import inverse_kinematics
from cdpr.trajectory import TABLE_II, ellipse, evaluate, explicit, table_ii, timed, waypoints


def test_ellipse_is_the_seed_closed_curve() -> None:
    path = ellipse(center=(0.5, -0.2, 1.0), radii=(2.8, 1.5), nodes=100)
    x, y, z = path.nodes.T
    assert path.nodes.shape == (100, 3)
    assert_allclose(((x - 0.5) / 2.8) ** 2 + ((y + 0.2) / 1.5) ** 2, 1.0, rtol=1e-12)
    assert_allclose(z, 1.0, rtol=0, atol=0)
    assert_allclose(path.nodes[0], [0.5, 1.3, 1.0], rtol=0, atol=1e-12)  # t = 0
    assert_allclose(path.nodes[25], [3.3, -0.2, 1.0], rtol=0, atol=1e-12)  # t = pi / 2
    assert not np.allclose(path.nodes[0], path.nodes[-1])  # the first node is not repeated


def test_waypoints_keep_every_corner_and_the_step() -> None:
    corners = np.array([[0.0, 0.0, 0.4], [1.0, 0.0, 0.4], [1.0, 0.35, 1.0]])
    path = waypoints(corners, step=0.1)
    spacing = np.linalg.norm(np.diff(path.nodes, axis=0), axis=1)
    assert np.all(spacing <= 0.1 + 1e-12)
    for corner in corners:
        assert np.min(np.linalg.norm(path.nodes - corner, axis=1)) < 1e-12
    assert np.all(np.diff(path.segment) >= 0)
    # nodes of a segment lie on it
    for k in range(2):
        on = path.nodes[path.segment == k]
        direction = (corners[k + 1] - corners[k]) / np.linalg.norm(corners[k + 1] - corners[k])
        offsets = on - corners[k]
        assert_allclose(np.cross(offsets, direction), 0.0, rtol=0, atol=1e-12)
    assert waypoints(corners, nodes_per_segment=4).nodes.shape == (9, 3)


def test_table_ii_is_the_seed_point_to_point_path() -> None:
    path = table_ii(step=0.05)
    assert_allclose(path.nodes[0], TABLE_II[0], rtol=0, atol=0)
    assert_allclose(path.nodes[-1], TABLE_II[0], rtol=0, atol=0)  # P11 = P1
    assert TABLE_II[2] == (2.5, -0.5, 1.4)
    assert len(TABLE_II) == 11
    assert path.segment.max() == 9


@pytest.mark.parametrize(
    "bad",
    [
        dict(points=[[0, 0, 0]], step=0.1),
        dict(points=[[0, 0, 0], [1, 0, 0]]),
        dict(points=[[0, 0, 0], [1, 0, 0]], step=0.1, nodes_per_segment=3),
        dict(points=[[0, 0, 0], [1, 0, 0]], step=-1.0),
        dict(points=[[0, 0, np.nan], [1, 0, 0]], step=0.1),
        dict(points=[[0, 0, 0], [1, 0, 0]], step=1e-310),  # a subnormal step: infinitely many nodes
    ],
)
def test_bad_waypoints_are_value_errors(bad: dict) -> None:
    with pytest.raises(ValueError):
        waypoints(bad.pop("points"), **bad)


def test_bad_ellipse_and_timing_name_the_argument() -> None:
    with pytest.raises(ValueError, match="radii"):
        ellipse(radii=(1.0, -1.0))
    with pytest.raises(ValueError, match="nodes"):
        ellipse(nodes=2)
    with pytest.raises(ValueError, match="speed"):
        timed(ellipse(), speed=0.0)
    with pytest.raises(ValueError, match="speed"):
        timed(ellipse(), speed="fast")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="time"):
        explicit([[0, 0, 1], [1, 0, 1]], time=[1.0, 1.0])
    with pytest.raises(ValueError, match="`speed` 1e-310 too small"):
        timed(ellipse(), speed=1e-310)
    with pytest.raises(ValueError, match="`acceleration` 1e-310 too small"):
        timed(ellipse(), speed=1.0, acceleration=1e-310)


def test_constant_speed_and_trapezoid_timing() -> None:
    path = waypoints([[0, 0, 1], [2, 0, 1]], nodes_per_segment=2000)
    constant = timed(path, speed=0.5)
    assert_allclose(constant.time, path.arc_length / 0.5, rtol=1e-12)
    trapezoid = timed(path, speed=0.5, acceleration=0.25)  # ramps of 0.5 m each
    t = trapezoid.time
    assert np.all(np.diff(t) > 0)
    assert_allclose(t[-1], 2.0 / 0.5 + 0.5 / 0.25, rtol=1e-9)  # S/v + v/a
    velocity = np.diff(path.arc_length) / np.diff(t)
    assert velocity.max() <= 0.5 * (1 + 1e-6)
    assert velocity[0] < 0.05 and velocity[-1] < 0.05
    triangle = timed(path, speed=10.0, acceleration=0.25)
    assert_allclose(triangle.time[-1], 2.0 * np.sqrt(2.0 / 0.25), rtol=1e-9)


def test_nodes_off_the_workspace_are_flagged_not_dropped() -> None:
    robot = presets.paper()
    path = ellipse(center=(0, 0, 1.0), radii=(3.9, 3.9), nodes=64)  # reaches past the box
    result = evaluate(robot, path)
    assert result.ik.status.shape == (64,)
    outside = result.summary["nodes_outside_workspace"]
    assert 0 < len(outside) < 64
    assert np.all(np.isnan(result.ik.sag_length[outside]))
    assert result.in_workspace.tolist() == (result.ik.status == "ok").tolist()


class _Offset:
    """A surrogate that is the exact sag plus a known error on one node."""

    def __init__(self, robot, offset: float, node: int, cable: int) -> None:
        self.robot, self.offset, self.node, self.cable = robot, offset, node, cable

    def predict(self, X):
        from cdpr.statics import inverse_kinematics

        sag = np.nan_to_num(inverse_kinematics(self.robot, X).sag_length)
        sag[self.node, self.cable] += self.offset
        return sag


def test_summary_equals_what_the_columns_say() -> None:
    robot = presets.paper()
    path = table_ii(step=0.1)
    result = evaluate(robot, path, surrogate=_Offset(robot, 0.004, node=17, cable=2))
    error = result.error
    assert error is not None and result.sag_predicted is not None
    assert result.summary["max_error_node"] == 17
    assert result.summary["max_error_cable"] == 2
    assert_allclose(result.summary["max_abs_error"], np.nanmax(np.abs(error)), rtol=1e-12)
    assert_allclose(result.summary["max_abs_error"], 0.004, rtol=1e-9)
    assert_allclose(result.summary["rmse"], np.sqrt(np.nanmean(error**2)), rtol=1e-12)
    assert_allclose(
        result.cable_length_predicted,
        result.ik.chord_length + result.sag_predicted,
        rtol=0,
        atol=1e-15,
    )
    jumps = result.summary["tension_jumps"]
    change = np.abs(np.diff(result.ik.tension_effector, axis=0))
    limit = np.array(result.summary["tension_jump_threshold"])
    expected = np.flatnonzero(np.any(change > limit, axis=1)) + 1
    assert jumps == expected.tolist()
    # an explicit threshold is used as it is, for every cable
    fixed = evaluate(robot, path, jump_threshold=100.0)
    assert fixed.summary["tension_jump_threshold"] == [100.0] * 4
    assert (
        fixed.summary["tension_jumps"]
        == (np.flatnonzero(np.any(change > 100.0, axis=1)) + 1).tolist()
    )


def test_lp_jumps_where_min_norm_is_continuous() -> None:
    # the paper's explanation of its largest errors: lp tensions jump along the closed curve
    robot = presets.paper()
    path = ellipse(nodes=720)
    lp = evaluate(robot, path, tension_method="lp")
    smooth = evaluate(robot, path, tension_method="min_norm")
    assert len(lp.summary["tension_jumps"]) >= 4  # where the lp vertex switches
    assert smooth.summary["tension_jumps"] == []
    # the largest sag jumps of lp are at tension jumps
    sag_change = np.abs(np.diff(lp.ik.sag_length, axis=0)).max(axis=1)
    assert int(np.argmax(sag_change)) + 1 in lp.summary["tension_jumps"]


def test_cable_speed_matches_the_chord_rate() -> None:
    robot = presets.paper()
    path = timed(waypoints([[-1, -1, 1], [1, 1.5, 1.5]], nodes_per_segment=400), speed=0.3)
    result = evaluate(robot, path, cable_model="straight")
    assert result.cable_speed is not None
    velocity = np.array([1, 1.5, 1.5]) - np.array([-1, -1, 1])
    velocity = 0.3 * velocity / np.linalg.norm(velocity)
    unit = (robot.anchors[None] - path.nodes[:, None]) / result.ik.chord_length[..., None]
    expected = -unit @ velocity  # d|A - P|/dt
    assert_allclose(result.cable_speed[1:-1], expected[1:-1], rtol=0, atol=1e-6)


def test_surrogate_of_the_wrong_shape_is_a_value_error() -> None:
    class Bad:
        def predict(self, X):
            return np.zeros((len(X), 3))

    with pytest.raises(ValueError, match="surrogate"):
        evaluate(presets.paper(), ellipse(nodes=10), surrogate=Bad())


class _BoxedSag:
    """A sag model trained (it says) on x, y in [-1, 1], z in [0.5, 2]: zero sag inside."""

    def __init__(self, robot) -> None:
        self.robot = robot
        self.input_range_ = np.array([[-1.0, 1.0], [-1.0, 1.0], [0.5, 2.0]])

    def predict(self, X):
        return np.zeros((len(X), self.robot.n_cables))


def test_nodes_outside_the_surrogates_training_box_are_flagged() -> None:
    robot = presets.paper()
    path = waypoints([[0, 0, 1], [2.5, 0, 1]], nodes_per_segment=10)  # x 0 .. 2.5
    result = evaluate(robot, path, surrogate=_BoxedSag(robot))
    assert result.out_of_domain is not None
    expected = path.nodes[:, 0] > 1.0
    assert result.out_of_domain.tolist() == expected.tolist()
    assert result.summary["nodes_out_of_domain"] == np.flatnonzero(expected).tolist()
    assert evaluate(robot, path).out_of_domain is None


class _DecoupledSag:
    def __init__(self, robot) -> None:
        self.robot = robot

    def predict(self, X):
        return np.nan_to_num(inverse_kinematics(self.robot, X).sag_length)


def test_position_error_per_model_and_in_the_summary() -> None:
    robot = presets.paper()
    # the last nodes leave the workspace (next to an anchor plane): flagged, NaN, not counted
    nodes = np.vstack([ellipse(nodes=40).nodes, [[0.0, 0.0, 3.99], [0.0, 0.0, 3.995]]])
    models = ("straight", "decoupled", "surrogate", "coupled")
    result = evaluate(robot, explicit(nodes), position_error=models, surrogate=_DecoupledSag(robot))
    inside = result.in_workspace
    assert inside[:40].all() and not inside[40:].any()
    assert set(result.position_error) == set(models)
    for model in models:
        assert result.position_error[model].shape == (42,)
        assert result.position_offset[model].shape == (42, 3)
        assert np.all(np.isnan(result.position_error[model][40:]))
    # the exact model's error is zero by construction
    assert np.max(result.position_error["coupled"][:40]) <= 1e-9
    expected = positioning_error(robot, nodes[:40], ("straight", "decoupled"))
    for model in ("straight", "decoupled"):
        assert_allclose(
            result.position_error[model][:40], expected.error[model], rtol=0, atol=1e-12
        )
        error = expected.error[model]
        summary = result.summary["position_error"][model]
        assert summary["max"] == pytest.approx(float(error.max()), rel=1e-12)
        assert summary["rmse"] == pytest.approx(float(np.sqrt(np.mean(error**2))), rel=1e-12)
        assert summary["nodes"] == 40
    assert_allclose(
        result.position_error["surrogate"][:40],
        result.position_error["decoupled"][:40],
        rtol=0,
        atol=1e-9,
    )


def test_position_error_is_optional_and_checked() -> None:
    robot = presets.paper()
    plain = evaluate(robot, ellipse(nodes=12))
    assert plain.positioning is None and plain.position_error == {}
    assert "position_error" not in plain.summary
    with pytest.raises(ValueError, match="surrogate"):
        evaluate(robot, ellipse(nodes=12), position_error=("surrogate",))
    with pytest.raises(ValueError, match="position_error"):
        evaluate(robot, ellipse(nodes=12), position_error=("exact",))
