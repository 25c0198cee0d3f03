"""Robot and Cable validation, presets against docs/physics.md, and the dict round trip."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from numpy.testing import assert_allclose

from cdpr import presets
from cdpr.robot import Cable, Robot
from tests.cdpr.conftest import robots

STEEL = Cable(linear_density=0.24)
SQUARE = ((4.0, 4.0, 4.0), (-4.0, 4.0, 4.0), (-4.0, -4.0, 4.0), (4.0, -4.0, 4.0))


def make(**changes: object) -> Robot:
    fields: dict[str, object] = {
        "anchors": SQUARE,
        "cable": STEEL,
        "tension_limits": (80.0, 3000.0),
        "end_effector_mass": 100.0,
    }
    fields.update(changes)
    return Robot(**fields)  # type: ignore[arg-type]


# -- validation: every message names the field ------------------------------------------------
@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"anchors": SQUARE[:2]}, "anchors"),
        ({"anchors": ((0.0, 0.0, 1.0),)}, "anchors"),
        ({"anchors": ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))}, "anchors"),
        ({"anchors": ((math.nan, 0, 4), *SQUARE[1:])}, "anchors"),
        ({"anchors": ((math.inf, 0, 4), *SQUARE[1:])}, "anchors"),
        ({"anchors": (SQUARE[0], SQUARE[0], SQUARE[2], SQUARE[3])}, "anchors"),
        ({"tension_limits": (3000.0, 80.0)}, "tension_limits"),
        ({"tension_limits": (80.0, 80.0)}, "tension_limits"),
        ({"tension_limits": (-1.0, 80.0)}, "tension_limits"),
        ({"tension_limits": (80.0, math.nan)}, "tension_limits"),
        ({"tension_limits": (80.0, math.inf)}, "tension_limits"),
        ({"tension_limits": (1.0, 2.0, 3.0)}, "tension_limits"),
        ({"end_effector_mass": -1.0}, "end_effector_mass"),
        ({"end_effector_mass": math.nan}, "end_effector_mass"),
        ({"external_force": (0.0, math.nan, 0.0)}, "external_force"),
        ({"external_force": (0.0, 0.0)}, "external_force"),
        ({"gravity": math.inf}, "gravity"),
        ({"cable_overrides": (None, None)}, "cable_overrides"),
        ({"workspace_box": ((0, 0, 0), (1, 1, 0))}, "workspace_box"),
    ],
)
def test_robot_validation_names_the_field(changes: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        make(**changes)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"linear_density": -0.1}, "linear_density"),
        ({"linear_density": math.nan}, "linear_density"),
        ({"linear_density": math.inf}, "linear_density"),
        ({"linear_density": 0.2, "axial_stiffness": 0.0}, "axial_stiffness"),
        ({"linear_density": 0.2, "axial_stiffness": -5.0}, "axial_stiffness"),
        ({"linear_density": 0.2, "axial_stiffness": math.inf}, "axial_stiffness"),
        ({"linear_density": 0.2, "diameter": -0.01}, "diameter"),
    ],
)
def test_cable_validation_names_the_field(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        Cable(**kwargs)


def test_robot_is_frozen_and_with_changes_validates() -> None:
    robot = make()
    with pytest.raises(AttributeError):
        robot.end_effector_mass = 5.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        robot.anchors[0, 0] = 1.0  # read-only array
    with pytest.raises(ValueError, match="end_effector_mass"):
        robot.with_changes(end_effector_mass=-3.0)
    heavier = robot.with_changes(end_effector_mass=150.0)
    assert heavier.end_effector_mass == 150.0
    assert robot.end_effector_mass == 100.0


def test_derived_quantities() -> None:
    stiff = Cable(linear_density=0.5, axial_stiffness=2.0e6)
    robot = make(
        cable_overrides=(None, stiff, None, None), external_force=(1.0, -2.0, 3.0), gravity=9.81
    )
    assert robot.n_cables == 4
    assert robot.cables[1] is stiff and robot.cables[0] == STEEL
    assert_allclose(robot.linear_density, [0.24, 0.5, 0.24, 0.24], rtol=0, atol=0)
    assert_allclose(
        robot.weight_per_length, np.array([0.24, 0.5, 0.24, 0.24]) * 9.81, rtol=1e-15, atol=0
    )
    assert_allclose(robot.inverse_stiffness, [0.0, 5e-7, 0.0, 0.0], rtol=1e-15, atol=0)
    assert_allclose(robot.wrench, [1.0, -2.0, 3.0 - 100.0 * 9.81], rtol=1e-15, atol=0)


# -- presets ---------------------------------------------------------------------------------
def test_paper_preset_matches_physics_md() -> None:
    robot = presets.paper()
    assert_allclose(robot.anchors, [[4, 4, 4], [-4, 4, 4], [-4, -4, 4], [4, -4, 4]], rtol=0, atol=0)
    assert robot.end_effector_mass == 100.0
    assert robot.cable.linear_density == 0.24
    assert robot.cable.axial_stiffness is None
    assert_allclose(robot.inverse_stiffness, np.zeros(4), rtol=0, atol=0)
    assert_allclose(robot.tension_limits, [80.0, 3000.0], rtol=0, atol=0)
    assert robot.gravity == 9.80665
    assert_allclose(robot.external_force, np.zeros(3), rtol=0, atol=0)
    assert_allclose(robot.wrench, [0.0, 0.0, -980.665], rtol=1e-15, atol=0)
    assert robot.workspace_box is not None
    assert_allclose(robot.workspace_box[0], [-3.5, -3.5, 0.2], rtol=0, atol=0)
    assert_allclose(robot.workspace_box[1], [3.5, 3.5, 3.0], rtol=0, atol=0)
    assert robot.name == "paper"


def test_paper_elastic_preset_adds_stiffness_only() -> None:
    base, elastic = presets.paper(), presets.paper_elastic()
    assert elastic.cable.axial_stiffness == 2.5e6
    assert_allclose(elastic.inverse_stiffness, np.full(4, 1 / 2.5e6), rtol=1e-15, atol=0)
    assert elastic.name == "paper-elastic"
    same = elastic.to_dict() | {"name": base.name, "cable": base.cable.to_dict()}
    assert same == base.to_dict()


def test_preset_registry() -> None:
    assert set(presets.PRESETS) == {"paper", "paper-elastic", "cogiro"}
    assert presets.get("paper") == presets.paper()
    assert presets.get("paper-elastic") == presets.paper_elastic()
    with pytest.raises(ValueError, match="paper"):
        presets.get("no-such-robot")


# -- interchange -----------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(robots(massless=None))
def test_dict_round_trip_through_json(robot: Robot) -> None:
    data = json.loads(json.dumps(robot.to_dict()))
    again = Robot.from_dict(data)
    assert again == robot
    assert again.to_dict() == robot.to_dict()
    assert_allclose(again.anchors, robot.anchors, rtol=0, atol=0)
    assert_allclose(again.inverse_stiffness, robot.inverse_stiffness, rtol=0, atol=0)
    assert_allclose(again.weight_per_length, robot.weight_per_length, rtol=0, atol=0)
    assert hash(again) == hash(robot)


def test_presets_round_trip() -> None:
    for factory in presets.PRESETS.values():
        robot = factory()
        assert Robot.from_dict(json.loads(json.dumps(robot.to_dict()))) == robot
