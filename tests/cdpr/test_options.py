"""One options value (IKOptions) with one set of defaults, and one table of tension methods."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from cdpr import plots, presets, statics, tension, trajectory, workspace
from cdpr.options import DEFAULT, METHODS, TENSION_METHODS, IKOptions, tension_method
from cdpr.statics import inverse_kinematics

PUBLIC = [
    statics.inverse_kinematics,
    workspace.is_feasible,
    workspace.sample_workspace,
    workspace.feasible_chunks,
    workspace.probe_grid,
    trajectory.evaluate,
    plots.workspace,
]


def test_the_defaults_are_the_seed_papers_method() -> None:
    assert DEFAULT == IKOptions() == IKOptions("catenary", "lp", "decoupled")
    assert tension.TENSION_METHODS == TENSION_METHODS == ("lp", "min_norm", "closed_form")


@pytest.mark.parametrize("function", PUBLIC, ids=lambda f: f"{f.__module__}.{f.__name__}")
def test_every_public_function_takes_the_three_keywords_and_options_without_own_defaults(
    function: object,
) -> None:
    parameters = inspect.signature(function).parameters  # type: ignore[arg-type]
    for name in ("cable_model", "tension_method", "statics", "options"):
        assert parameters[name].default is None, name
        assert parameters[name].kind is inspect.Parameter.KEYWORD_ONLY, name


def test_defaults_keywords_and_options_give_the_same_solve() -> None:
    robot = presets.paper()
    poses = np.array([[0.0, 0.0, 1.0], [2.5, -1.0, 2.0], [3.9, 3.9, 0.1]])
    implicit = inverse_kinematics(robot, poses)
    explicit = inverse_kinematics(
        robot, poses, cable_model="catenary", tension_method="lp", statics="decoupled"
    )
    given = inverse_kinematics(robot, poses, options=IKOptions())
    for field in dataclasses.fields(implicit):
        for other in (explicit, given):
            assert_array_equal(getattr(other, field.name), getattr(implicit, field.name))
    # is_feasible now defaults to the sagging cables too.
    assert_array_equal(workspace.is_feasible(robot, poses), implicit.ok)


def test_a_keyword_replaces_its_field_of_options() -> None:
    robot = presets.paper()
    poses = np.array([[0.5, 0.5, 2.0]])
    coupled = IKOptions(statics="coupled", tension_method="min_norm")
    mixed = inverse_kinematics(robot, poses, options=coupled, cable_model="straight")
    straight = inverse_kinematics(robot, poses, cable_model="straight", tension_method="min_norm")
    assert_array_equal(mixed.tension_anchor, straight.tension_anchor)
    assert IKOptions.of(coupled, statics="decoupled") == IKOptions(tension_method="min_norm")
    assert IKOptions.of(coupled) is coupled and IKOptions.of() is DEFAULT


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"cable_model": "elastic"}, "cable_model"),
        ({"tension_method": "simplex"}, "tension_method"),
        ({"statics": ""}, "statics"),
    ],
)
def test_bad_choices_are_value_errors_naming_the_field(kwargs: dict[str, str], name: str) -> None:
    with pytest.raises(ValueError, match=name):
        IKOptions(**kwargs)
    with pytest.raises(ValueError, match=name):
        IKOptions.of(IKOptions(), **kwargs)
    with pytest.raises(ValueError, match="options"):
        IKOptions.of({"cable_model": "straight"})  # type: ignore[arg-type]
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT.statics = "coupled"  # type: ignore[misc]
    with pytest.raises(ValueError, match="method"):
        tension_method("simplex", "method")


@pytest.mark.parametrize("name", TENSION_METHODS)
def test_a_methods_costs_are_its_objective_in_the_unknowns(name: str) -> None:
    # Tensions affine in the unknowns, t = offset + slope x: the bounded problem's objective
    # (linear: c . x; quadratic: 1/2 |a + b x|^2) is the method's objective up to a constant.
    method = METHODS[name]
    rng = np.random.default_rng(3)
    offset, slope = rng.uniform(-50, 50, 4), rng.uniform(0.5, 2.0, 4)
    middle = 1540.0
    linear_cost, quad_offset, quad_scale = method.costs(offset, slope, middle)

    def problem_objective(x: np.ndarray) -> float:
        if linear_cost is not None:
            return float(linear_cost @ x)
        residual = quad_offset + quad_scale * x
        return 0.5 * float(residual @ residual)

    x0, x1 = rng.uniform(100, 2000, 4), rng.uniform(100, 2000, 4)
    value0, gradient0 = method.objective(offset + slope * x0, slope, middle)
    value1, _ = method.objective(offset + slope * x1, slope, middle)
    assert_allclose(
        value1 - value0, problem_objective(x1) - problem_objective(x0), rtol=1e-12, atol=1e-9
    )
    # The gradient with respect to x, checked by central differences.
    step = 1e-4
    numeric = [
        (
            method.objective(offset + slope * (x0 + step * e), slope, middle)[0]
            - method.objective(offset + slope * (x0 - step * e), slope, middle)[0]
        )
        / (2 * step)
        for e in np.eye(4)
    ]
    assert_allclose(gradient0, numeric, rtol=1e-7, atol=1e-6)
    assert method.linear == (name == "lp") and method.pott_closed_form == (name == "closed_form")
