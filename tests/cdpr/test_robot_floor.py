"""The robot's optional ``floor``: validated, carried by ``to_dict`` only when set."""

from __future__ import annotations

import math
import re

import pytest

from cdpr import presets
from cdpr.reasons import floor_height
from cdpr.robot import Robot

PAPER_KEYS = {
    "name",
    "anchors",
    "cable",
    "cable_overrides",
    "tension_limits",
    "end_effector_mass",
    "external_force",
    "gravity",
    "workspace_box",
}


def test_a_robot_without_a_floor_is_described_as_before() -> None:
    paper = presets.paper()
    assert paper.floor is None and set(paper.to_dict()) <= PAPER_KEYS | {"platform"}
    assert "floor" not in paper.to_dict()
    rebuilt = Robot.from_dict(paper.to_dict())
    assert rebuilt == paper and hash(rebuilt) == hash(paper)
    # The derived floor: min(0, the lowest anchor, the box's bottom).
    assert floor_height(paper) == 0.0
    assert floor_height(paper.with_changes(workspace_box=([-3, -3, -1], [3, 3, 3]))) == -1.0


def test_a_floor_round_trips_and_changes_equality() -> None:
    paper = presets.paper()
    floored = paper.with_changes(floor=-0.5)
    assert floored.to_dict()["floor"] == -0.5 and floor_height(floored) == -0.5
    assert Robot.from_dict(floored.to_dict()) == floored
    assert floored != paper and hash(floored) != hash(paper)
    assert isinstance(paper.with_changes(floor=1).floor, float)


@pytest.mark.parametrize(
    ("floor", "message"),
    [
        (4.0, "`floor` must be below every anchor (the lowest is at z = 4 m)"),
        (7.0, "`floor` must be below every anchor"),
        (math.nan, "`floor` must be finite"),
        ("low", "`floor` must be a number"),
    ],
)
def test_a_bad_floor_is_a_value_error_naming_it(floor: object, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        presets.paper().with_changes(floor=floor)
