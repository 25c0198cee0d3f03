"""One options surface: the three method keywords, one set of defaults (cdpr.options), one
validated value (IKOptions) and one table of tension methods."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from cdpr import (
    forward,
    plots,
    positioning,
    presets,
    statics,
    surrogate,
    tension,
    trajectory,
    workspace,
)
from cdpr.options import (
    DEFAULT,
    DEFAULT_CABLE_MODEL,
    DEFAULT_STATICS,
    DEFAULT_TENSION_METHOD,
    DEFAULTS,
    METHODS,
    TENSION_METHODS,
    IKOptions,
    tension_method,
)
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
    assert (DEFAULT_CABLE_MODEL, DEFAULT_TENSION_METHOD, DEFAULT_STATICS) == (
        "catenary",
        "lp",
        "decoupled",
    )
    assert dict(DEFAULTS) == dataclasses.asdict(DEFAULT) == DEFAULT.keywords()
    with pytest.raises(TypeError):
        DEFAULTS["statics"] = "coupled"  # type: ignore[index]
    assert tension.TENSION_METHODS == TENSION_METHODS == ("lp", "min_norm", "closed_form")


@pytest.mark.parametrize("function", PUBLIC, ids=lambda f: f"{f.__module__}.{f.__name__}")
def test_every_public_function_takes_the_three_keywords_without_own_defaults(
    function: object,
) -> None:
    parameters = inspect.signature(function).parameters  # type: ignore[arg-type]
    for name in ("cable_model", "tension_method", "statics"):
        assert parameters[name].default is None, name
        assert parameters[name].kind is inspect.Parameter.KEYWORD_ONLY, name
    assert "options" not in parameters


@pytest.mark.parametrize(
    ("function", "name", "default"),
    [
        (forward.forward_kinematics, "cable_model", DEFAULT_CABLE_MODEL),
        (positioning.model_cable_lengths, "tension_method", DEFAULT_TENSION_METHOD),
        (positioning.positioning_error, "tension_method", DEFAULT_TENSION_METHOD),
        (positioning.workspace_map, "tension_method", DEFAULT_TENSION_METHOD),
        (positioning.workspace_map, "statics", DEFAULT_STATICS),
        (surrogate.fit_surrogate, "statics", DEFAULT_STATICS),
    ],
    ids=lambda value: getattr(value, "__name__", str(value)),
)
def test_functions_with_a_stated_default_read_it_from_the_options(
    function: object, name: str, default: str
) -> None:
    parameters = inspect.signature(function).parameters  # type: ignore[arg-type]
    assert parameters[name].default == default
    assert "options" not in parameters


def test_defaults_keywords_and_options_give_the_same_solve() -> None:
    robot = presets.paper()
    poses = np.array([[0.0, 0.0, 1.0], [2.5, -1.0, 2.0], [3.9, 3.9, 0.1]])
    implicit = inverse_kinematics(robot, poses)
    explicit = inverse_kinematics(
        robot, poses, cable_model="catenary", tension_method="lp", statics="decoupled"
    )
    for field in dataclasses.fields(implicit):
        assert_array_equal(getattr(explicit, field.name), getattr(implicit, field.name))
    # is_feasible now defaults to the sagging cables too.
    assert_array_equal(workspace.is_feasible(robot, poses), implicit.ok)


def test_a_keyword_replaces_its_field_of_the_validated_value() -> None:
    coupled = IKOptions(statics="coupled", tension_method="min_norm")
    assert IKOptions.of(coupled, statics="decoupled") == IKOptions(tension_method="min_norm")
    assert IKOptions.of(statics="coupled", tension_method="min_norm") == coupled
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
