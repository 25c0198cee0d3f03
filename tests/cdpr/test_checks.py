"""cdpr.checks: the plausibility of a robot against physics."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr import presets
from cdpr.checks import CATENARY_MIN_PEAK, check_robot, feasible_fraction
from cdpr.robot import Cable, Robot

RIG = Robot(
    name="rig",
    anchors=[[10, 7.5, 10], [-10, 7.5, 10], [-10, -7.5, 10], [10, -7.5, 10]],
    cable=Cable(0.3, 8e6),
    tension_limits=[100, 5000],
    end_effector_mass=15,
    workspace_box=([-9, -6.5, 0.5], [9, 6.5, 9]),
)


@pytest.mark.parametrize("name", sorted(presets.PRESETS))
def test_every_preset_passes(name: str) -> None:
    assert check_robot(presets.get(name)) == []


def test_the_least_peak_tension_of_a_level_catenary() -> None:
    u = np.linspace(0.5, 2.0, 200001)
    assert np.min(np.cosh(u) / (2 * u)) == pytest.approx(CATENARY_MIN_PEAK, rel=1e-6)


def test_density_in_grams_is_an_error_naming_the_cable() -> None:
    (finding,) = check_robot(RIG.with_changes(cable=Cable(300.0, 8e6)))
    assert (finding.severity, finding.field, finding.code) == (
        "error",
        ("cable", "linear_density"),
        "cable_too_heavy",
    )
    # Just below the bound there is no error: 0.3 kg/m passes (it warns about tau_min only).
    assert [f.code for f in check_robot(RIG)] == ["mostly_infeasible"]


def test_an_override_is_named_by_its_index() -> None:
    heavy = (None, Cable(300.0), None, None)
    (finding,) = check_robot(RIG.with_changes(cable_overrides=heavy))
    assert finding.field == ("cable_overrides", 1, "linear_density")


def test_box_outside_and_load_too_heavy() -> None:
    box = ([-9, -6.5, 0.5], [29, 6.5, 11])
    (finding,) = check_robot(RIG.with_changes(workspace_box=box))
    assert finding.field == ("workspace_box", "max") and "x = 29" in finding.message
    assert "above the highest anchor" in finding.message
    (finding,) = check_robot(RIG.with_changes(end_effector_mass=15000.0))
    assert finding.field == ("end_effector_mass",)


def test_the_tension_floor_warning_states_fraction_and_height() -> None:
    fraction, lowest, below = feasible_fraction(RIG)
    assert 0 < fraction < 0.5 and lowest is not None and below is not None and below < lowest
    (finding,) = check_robot(RIG)
    assert f"{100 * fraction:.0f} %" in finding.message
    assert f"nothing below z = {lowest:.3g} m" in finding.message
    # No pose at or below the layer under it is feasible, and some at it are.
    assert below < 5.5 < lowest + 1.5
    assert check_robot(RIG.with_changes(tension_limits=[10.0, 5000.0])) == []


def test_anchors_in_mm() -> None:
    paper = presets.paper()
    weightless = paper.with_changes(
        anchors=paper.anchors * 1000, workspace_box=None, cable=Cable(0.0)
    )
    assert [f.code for f in check_robot(weightless)] == ["anchors_in_mm"]
    heavy = paper.with_changes(anchors=paper.anchors * 1000, workspace_box=None)
    codes = [(f.severity, f.code) for f in check_robot(heavy)]
    assert codes == [("error", "cable_too_heavy"), ("warning", "anchors_in_mm")]
    assert "mm" in check_robot(heavy)[0].message
