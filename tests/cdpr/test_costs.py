"""The cost estimates of the solvers (cdpr.costs), which the service's compute pool admits
work by."""

from __future__ import annotations

import pytest

from cdpr.costs import PER_CALL_SECONDS, estimate_fk_seconds, estimate_ik_seconds


def test_an_empty_call_costs_the_per_call_overhead() -> None:
    assert estimate_ik_seconds(0, 4, "catenary", "decoupled") == PER_CALL_SECONDS
    assert estimate_fk_seconds(0, 8) == PER_CALL_SECONDS


@pytest.mark.parametrize("n_cables", [4, 8, 16])
def test_ik_grows_linearly_with_poses_and_orders_the_statics(n_cables: int) -> None:
    def per_pose(cable_model: str, statics: str) -> float:
        one = estimate_ik_seconds(1000, n_cables, cable_model, statics) - PER_CALL_SECONDS
        two = estimate_ik_seconds(2000, n_cables, cable_model, statics) - PER_CALL_SECONDS
        assert two == pytest.approx(2 * one)
        return one / 1000

    straight = per_pose("straight", "coupled")  # the straight model ignores the statics
    assert straight == per_pose("straight", "decoupled")
    assert straight <= per_pose("catenary", "decoupled") < per_pose("catenary", "coupled")


def test_redundant_robots_cost_more_per_pose() -> None:
    for statics in ("decoupled", "coupled"):
        four = estimate_ik_seconds(100, 4, "catenary", statics)
        eight = estimate_ik_seconds(100, 8, "catenary", statics)
        sixteen = estimate_ik_seconds(100, 16, "catenary", statics)
        assert four < eight <= sixteen


def test_fk_is_linear_in_sets_times_cables() -> None:
    base = estimate_fk_seconds(100, 4) - PER_CALL_SECONDS
    assert estimate_fk_seconds(200, 4) - PER_CALL_SECONDS == pytest.approx(2 * base)
    assert estimate_fk_seconds(100, 8) - PER_CALL_SECONDS == pytest.approx(2 * base)
