"""cdpr.checks: the plausibility of a robot against physics."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr import presets
from cdpr.checks import (
    CATENARY_MIN_PEAK,
    check_robot,
    feasibility,
    feasible_fraction,
    sample_region,
)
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
    # The load is too light for tau_min there, and lowering it would sag cables to the floor.
    assert "tau_min binds" in finding.message and "dip below the floor" in finding.message
    assert check_robot(RIG.with_changes(tension_limits=[30.0, 5000.0])) == []


def test_slack_cables_on_the_floor_count_as_infeasible() -> None:
    # tau_min = 10 N: every pose solves, but most hang a cable below the floor (z = 0).
    slack = RIG.with_changes(tension_limits=[10.0, 5000.0])
    found = feasibility(slack)
    assert found.fraction < 0.5 and found.binding["cable_below_floor"] > found.infeasible / 2
    (finding,) = check_robot(slack)
    assert "a cable would dip below the floor (z = 0 m)" in finding.message
    assert "a higher tau_min" in finding.message


def test_without_a_box_the_region_under_the_anchors_is_sampled() -> None:
    boxless = RIG.with_changes(workspace_box=None)
    low, high, source = sample_region(boxless)
    assert source == "anchors"
    np.testing.assert_allclose(low, [-10, -7.5, 0], rtol=0, atol=0)
    np.testing.assert_allclose(high, [10, 7.5, 10], rtol=0, atol=0)
    (finding,) = check_robot(boxless)
    assert finding.code == "mostly_infeasible" and "no `workspace_box` is set" in finding.message
    found = feasibility(boxless)
    assert f"{100 * found.fraction:.0f} %" in finding.message
    # Nothing is feasible below 5 m, and tau_min binds at every infeasible pose.
    assert found.below is not None and found.below >= 5.0 - 1e-9
    assert found.binding["tau_min"] == found.infeasible
    assert check_robot(boxless.with_changes(tension_limits=[30.0, 5000.0])) == []
    # A declared floor moves the region's bottom.
    assert sample_region(boxless.with_changes(floor=2.0))[0][2] == 2.0


def test_a_low_tau_max_is_named_as_the_binding_limit() -> None:
    tight = RIG.with_changes(tension_limits=[30.0, 150.0], workspace_box=None)
    found = feasibility(tight)
    assert found.fraction < 0.5 and found.binding["tau_max"] > 0
    assert sum(found.binding.values()) == found.infeasible
    (finding,) = check_robot(tight)
    assert "tau_max binds (solved with tau_max = 150000 N)" in finding.message
    # Every pose called tau_max-bound solves with the upper limit raised, and not without it.
    stronger = tight.with_changes(tension_limits=[30.0, 1.5e5])
    assert feasibility(stronger).fraction > found.fraction


def test_a_box_below_the_floor_is_a_warning() -> None:
    floored = RIG.with_changes(floor=1.0, tension_limits=[30.0, 5000.0])
    codes = [(f.field, f.code) for f in check_robot(floored)]
    assert (("workspace_box", "min"), "box_below_floor") in codes
    assert check_robot(floored.with_changes(floor=0.0)) == []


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
