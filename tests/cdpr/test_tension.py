"""Tension distribution against the per-pose references of tests/cdpr/reference.py.

One mixin of checks runs against every method (STYLE.md); the lp-only checks (ties, HiGHS
objective) live in ``TestLP``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from cdpr import presets
from cdpr.robot import Cable, Robot
from cdpr.tension import TENSION_METHODS, distribute
from tests.cdpr import reference as ref
from tests.cdpr.conftest import robot_and_poses, robots

# Tensions must agree to 1e-6 N (issue 2). The enumeration reference is exact to rounding
# (a pseudo-inverse of a 3 x k matrix), so the only relative part is for conditioning.
TENSION_ATOL = 1e-6
TENSION_RTOL = 1e-12

# differing_executors: the mixin's property tests run once per method subclass, by design
RANDOM = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.differing_executors,
    ],
)


def equilibrium_tolerance(robot: Robot) -> float:
    return 1e-9 * (1.0 + float(np.linalg.norm(robot.wrench)))


def describe(robot: Robot, pose: np.ndarray) -> str:
    return f"robot={robot.to_dict()!r} pose={pose.tolist()!r}"


def paper_poses(n: int, seed: int) -> np.ndarray:
    """Random points in and around the paper's workspace box (some infeasible)."""
    rng = np.random.default_rng(seed)
    low, high = np.array([-3.9, -3.9, 0.0]), np.array([3.9, 3.9, 3.9])
    return low + rng.random((n, 3)) * (high - low)


class TensionChecks:
    method: str

    def check_against_reference(self, robot: Robot, poses: np.ndarray) -> int:
        """Compare every pose with the reference; return how many ok poses were compared."""
        result = distribute(robot, poses, method=self.method)
        compared = 0
        for k, pose in enumerate(poses):
            expected = ref.reference_tension(robot, pose, self.method)
            if expected.ambiguous:
                continue
            where = describe(robot, pose)
            assert result.status[k] == expected.status, (
                f"{self.method}: status {result.status[k]!r}, reference {expected.status!r} "
                f"(margin {expected.details.get('margin')}) for {where}"
            )
            if expected.status != "ok":
                continue
            compared += 1
            self.compare_ok(robot, pose, result.tensions[k], expected, where)
        return compared

    def compare_ok(
        self,
        robot: Robot,
        pose: np.ndarray,
        tensions: np.ndarray,
        expected: ref.TensionReference,
        where: str,
    ) -> None:
        assert_allclose(
            tensions,
            expected.tensions,
            rtol=TENSION_RTOL,
            atol=TENSION_ATOL,
            err_msg=f"{self.method} tensions for {where}",
        )

    # -- agreement with the reference ----------------------------------------------------------
    @RANDOM
    @given(robot_and_poses())
    def test_matches_reference_on_random_robots(self, case: tuple[Robot, np.ndarray]) -> None:
        robot, poses = case
        self.check_against_reference(robot, poses)

    def test_matches_reference_on_many_paper_poses(self) -> None:
        # m = 4: the core's exact one-dimensional path, over feasible and infeasible points
        robot = presets.paper()
        compared = self.check_against_reference(robot, paper_poses(300, seed=1))
        assert compared > 100  # the sample must exercise the feasible workspace

    def test_matches_reference_with_external_force_and_light_load(self) -> None:
        robot = presets.paper().with_changes(
            end_effector_mass=5.0, external_force=(120.0, -40.0, 30.0)
        )
        self.check_against_reference(robot, paper_poses(150, seed=2))

    # -- invariants ----------------------------------------------------------------------------
    @RANDOM
    @given(robot_and_poses(max_poses=10))
    def test_invariants(self, case: tuple[Robot, np.ndarray]) -> None:
        robot, poses = case
        n, m = len(poses), robot.n_cables
        result = distribute(robot, poses, method=self.method)
        assert result.tensions.shape == (n, m)
        assert result.tensions.dtype == np.float64
        assert result.status.shape == (n,)
        assert result.residual.shape == (n,)
        assert set(result.status.tolist()) <= {"ok", "infeasible", "invalid"}
        lo, hi = robot.tension_limits
        bound_tol = 1e-9 * (1.0 + hi)
        for k, pose in enumerate(poses):
            if result.status[k] != "ok":
                assert np.all(np.isnan(result.tensions[k])), describe(robot, pose)
                continue
            tensions = result.tensions[k]
            residual = ref.straight_residual(robot, pose, tensions)
            assert residual <= equilibrium_tolerance(robot), describe(robot, pose)
            assert_allclose(result.residual[k], residual, rtol=0, atol=equilibrium_tolerance(robot))
            assert np.all(tensions >= lo - bound_tol), describe(robot, pose)
            assert np.all(tensions <= hi + bound_tol), describe(robot, pose)

    @settings(
        max_examples=10, deadline=None, suppress_health_check=[HealthCheck.differing_executors]
    )
    @given(robot_and_poses(max_poses=5))
    def test_single_pose_equals_row_of_batch(self, case: tuple[Robot, np.ndarray]) -> None:
        robot, poses = case
        batch = distribute(robot, poses, method=self.method)
        for k, pose in enumerate(poses):
            single = distribute(robot, pose, method=self.method)
            assert single.tensions.shape == (1, robot.n_cables)
            assert single.status.tolist() == [batch.status[k]]
            assert_allclose(
                single.tensions[0], batch.tensions[k], rtol=1e-12, atol=1e-9, equal_nan=True
            )
            # a list of one pose is the same as the (3,) pose
            listed = distribute(robot, [pose.tolist()], method=self.method)
            assert listed.status.tolist() == [batch.status[k]]

    def test_rows_do_not_interact(self) -> None:
        robot = presets.paper()
        poses = paper_poses(40, seed=3)
        whole = distribute(robot, poses, method=self.method)
        reversed_ = distribute(robot, poses[::-1], method=self.method)
        assert whole.status.tolist() == reversed_.status[::-1].tolist()
        assert_allclose(
            whole.tensions, reversed_.tensions[::-1], rtol=1e-12, atol=1e-9, equal_nan=True
        )

    # -- bad poses are a status ------------------------------------------------------------------
    def test_bad_poses_are_invalid_not_exceptions(self) -> None:
        robot = presets.paper()
        poses = np.array(
            [
                [0.0, 0.0, 1.0],
                [math.nan, 0.0, 1.0],
                [0.0, math.inf, 1.0],
                [4.0, 4.0, 4.0],  # exactly on anchor 1
                [-4.0, -4.0, 4.0],  # exactly on anchor 3
                [1.0, -1.0, 1.5],
                [0.0, 0.0, 4.0],  # level with every anchor: U has rank 2
            ]
        )
        result = distribute(robot, poses, method=self.method)
        assert result.status.tolist() == [
            "ok",
            "invalid",
            "invalid",
            "invalid",
            "invalid",
            "ok",
            "invalid",
        ]
        assert np.all(np.isnan(result.tensions[[1, 2, 3, 4, 6]]))
        assert np.all(np.isfinite(result.tensions[[0, 5]]))
        alone = distribute(robot, [math.nan, math.nan, math.nan], method=self.method)
        assert alone.status.tolist() == ["invalid"]

    def test_empty_batch(self) -> None:
        result = distribute(presets.paper(), np.zeros((0, 3)), method=self.method)
        assert result.tensions.shape == (0, 4)
        assert result.status.shape == (0,)

    # -- physics of the symmetric frame ---------------------------------------------------------
    @pytest.mark.parametrize("z", [0.2, 1.0, 2.5])
    def test_paper_centre_has_equal_tensions(self, z: float) -> None:
        robot = presets.paper()
        result = distribute(robot, [0.0, 0.0, z], method=self.method)
        assert result.status.tolist() == ["ok"]
        u_z = (4.0 - z) / math.sqrt(32.0 + (4.0 - z) ** 2)
        expected = max(robot.end_effector_mass * robot.gravity / (4 * u_z), 80.0)
        assert_allclose(result.tensions[0], np.full(4, expected), rtol=0, atol=TENSION_ATOL)

    def test_paper_mirror_symmetry(self) -> None:
        # mirroring x permutes anchors 1<->2 and 3<->4; the (tie-broken) answer must follow
        robot = presets.paper()
        poses = paper_poses(60, seed=4)
        mirrored = poses * np.array([-1.0, 1.0, 1.0])
        a = distribute(robot, poses, method=self.method)
        b = distribute(robot, mirrored, method=self.method)
        assert a.status.tolist() == b.status.tolist()
        assert_allclose(
            a.tensions, b.tensions[:, [1, 0, 3, 2]], rtol=0, atol=TENSION_ATOL, equal_nan=True
        )


class TestLP(TensionChecks):
    method = "lp"

    def compare_ok(
        self,
        robot: Robot,
        pose: np.ndarray,
        tensions: np.ndarray,
        expected: ref.TensionReference,
        where: str,
    ) -> None:
        # the objective always; the tensions where the optimum is unique (issue 2)
        scale = 1.0 + abs(expected.objective)
        assert_allclose(
            np.sum(tensions),
            expected.objective,
            rtol=0,
            atol=1e-9 * scale,
            err_msg=f"lp objective for {where}",
        )
        if expected.unique and not expected.tie_ambiguous:
            assert_allclose(
                tensions,
                expected.tensions,
                rtol=TENSION_RTOL,
                atol=TENSION_ATOL,
                err_msg=f"lp (unique optimum) tensions for {where}",
            )

    def check_ties(self, robot: Robot, poses: np.ndarray) -> int:
        result = distribute(robot, poses, method="lp")
        ties = 0
        for k, pose in enumerate(poses):
            expected = ref.reference_tension(robot, pose, "lp")
            if expected.ambiguous or expected.tie_ambiguous or expected.status != "ok":
                continue
            if not expected.unique:
                ties += 1
            # docs/physics.md: ties are broken by the least norm among all optimal solutions
            assert_allclose(
                result.tensions[k],
                expected.tensions,
                rtol=TENSION_RTOL,
                atol=TENSION_ATOL,
                err_msg=f"lp least-norm tie-break for {describe(robot, pose)}",
            )
        return ties

    def test_ties_broken_by_least_norm_on_symmetry_planes(self) -> None:
        robot = presets.paper()
        rng = np.random.default_rng(5)
        t = rng.uniform(-3.0, 3.0, 40)
        z = rng.uniform(0.2, 3.0, 40)
        zero = np.zeros_like(t)
        poses = np.vstack(
            [
                np.column_stack([t, zero, z]),
                np.column_stack([zero, t, z]),
                np.column_stack([t, t, z]),
                np.column_stack([t, -t, z]),
            ]
        )
        ties = self.check_ties(robot, poses)
        assert ties > 20  # the symmetry planes of the paper frame are full of ties

    @RANDOM
    @given(robot_and_poses())
    def test_ties_broken_by_least_norm_on_random_robots(
        self, case: tuple[Robot, np.ndarray]
    ) -> None:
        self.check_ties(*case)

    @RANDOM
    @given(robot_and_poses())
    def test_objective_not_above_highs(self, case: tuple[Robot, np.ndarray]) -> None:
        robot, poses = case
        result = distribute(robot, poses, method="lp")
        for k, pose in enumerate(poses):
            if result.status[k] != "ok":
                continue
            geometry = ref.pose_geometry(robot, pose)
            status, value = ref.highs_least_sum(
                geometry.structure, robot.wrench, *robot.tension_limits
            )
            assert status == 0, describe(robot, pose)
            assert np.sum(result.tensions[k]) <= value + 1e-9 * (1 + abs(value)), describe(
                robot, pose
            )


class TestMinNorm(TensionChecks):
    method = "min_norm"


class TestClosedForm(TensionChecks):
    method = "closed_form"


# -- across methods ----------------------------------------------------------------------------
@RANDOM
@given(robot_and_poses(min_cables=3, max_cables=3))
def test_three_cables_all_methods_agree(case: tuple[Robot, np.ndarray]) -> None:
    # with m = 3 the equilibrium fixes the tensions: every method returns them or "infeasible"
    robot, poses = case
    results = [distribute(robot, poses, method=method) for method in TENSION_METHODS]
    for k, pose in enumerate(poses):
        expected = ref.reference_tension(robot, pose, "lp")
        if expected.ambiguous:
            continue
        for method, result in zip(TENSION_METHODS, results, strict=True):
            assert result.status[k] == expected.status, (method, describe(robot, pose))
            if expected.status == "ok":
                assert_allclose(
                    result.tensions[k],
                    expected.tensions,
                    rtol=TENSION_RTOL,
                    atol=TENSION_ATOL,
                    err_msg=f"{method} {describe(robot, pose)}",
                )


@RANDOM
@given(robot_and_poses())
def test_lp_and_min_norm_share_the_feasible_set(case: tuple[Robot, np.ndarray]) -> None:
    robot, poses = case
    lp = distribute(robot, poses, method="lp")
    min_norm = distribute(robot, poses, method="min_norm")
    closed = distribute(robot, poses, method="closed_form")
    for k, pose in enumerate(poses):
        expected = ref.reference_tension(robot, pose, "lp")
        if expected.ambiguous:
            continue
        assert lp.status[k] == min_norm.status[k], describe(robot, pose)
        if expected.status == "ok":
            # min_norm has the least norm, lp the least sum, of all feasible distributions
            slack = 1e-9 * (1 + robot.tension_limits[1] * robot.n_cables)
            assert np.linalg.norm(min_norm.tensions[k]) <= np.linalg.norm(lp.tensions[k]) + slack
            assert np.sum(lp.tensions[k]) <= np.sum(min_norm.tensions[k]) + slack
            if closed.status[k] == "ok":
                assert np.sum(lp.tensions[k]) <= np.sum(closed.tensions[k]) + slack
        else:
            # closed_form cannot find what does not exist
            assert closed.status[k] == expected.status, describe(robot, pose)


# -- arguments ---------------------------------------------------------------------------------
def test_method_names() -> None:
    assert TENSION_METHODS == ("lp", "min_norm", "closed_form")


@pytest.mark.parametrize("method", ["simplex", "LP", "", "min-norm"])
def test_unknown_method_is_a_value_error_naming_it(method: str) -> None:
    with pytest.raises(ValueError, match="method"):
        distribute(presets.paper(), [0.0, 0.0, 1.0], method=method)


@pytest.mark.parametrize(
    "poses",
    [
        [0.0, 1.0],
        [0.0, 1.0, 2.0, 3.0],
        np.zeros((4, 2)),
        np.zeros((2, 3, 3)),
        np.zeros((3, 4)),
        "origin",
        [["a", "b", "c"]],
    ],
)
def test_malformed_poses_are_a_value_error_naming_them(poses: object) -> None:
    with pytest.raises(ValueError, match="poses"):
        distribute(presets.paper(), poses, method="lp")  # type: ignore[arg-type]


def test_singular_structure_on_a_planar_robot_is_invalid() -> None:
    # all anchors and the pose in one horizontal plane: U has rank 2
    robot = Robot(
        anchors=[(3, 0, 2), (-2, 2, 2), (-2, -2, 2), (0, 3, 2)],
        cable=Cable(linear_density=0.1),
        tension_limits=(1, 1000),
        end_effector_mass=10,
    )
    for method in TENSION_METHODS:
        result = distribute(robot, [[0.1, 0.2, 2.0], [0.1, 0.2, 1.0]], method=method)
        assert result.status[0] == "invalid", method


# -- the references themselves -----------------------------------------------------------------
@settings(max_examples=25, deadline=None)
@given(robots(), st.integers(0, 2**32 - 1))
def test_reference_enumeration_agrees_with_highs_and_slsqp(robot: Robot, seed: int) -> None:
    from scipy.optimize import minimize

    low, high = robot.workspace_box  # type: ignore[misc]
    pose = low + np.random.default_rng(seed).random(3) * (high - low)
    lp = ref.reference_tension(robot, pose, "lp")
    if lp.ambiguous or lp.status != "ok":
        return
    assert lp.details["highs_status"] == 0
    assert_allclose(lp.objective, lp.details["highs_value"], rtol=1e-9, atol=1e-9)
    norm = ref.reference_tension(robot, pose, "min_norm")
    geometry = ref.pose_geometry(robot, pose)
    lo, hi = robot.tension_limits
    slsqp = minimize(
        lambda t: 0.5 * t @ t / hi**2,
        np.clip(norm.tensions * 1.01, lo, hi),
        jac=lambda t: t / hi**2,
        method="SLSQP",
        bounds=[(lo, hi)] * robot.n_cables,
        constraints=[
            {
                "type": "eq",
                "fun": lambda t: (geometry.structure @ t + robot.wrench) / hi,
                "jac": lambda t: geometry.structure / hi,
            }
        ],
        options={"ftol": 1e-15, "maxiter": 500},
    )
    # SLSQP stops at ~1e-8 relative: this only guards the enumeration against gross mistakes
    assert np.linalg.norm(norm.tensions) <= np.linalg.norm(slsqp.x) * (1 + 1e-9)
    assert_allclose(norm.tensions, slsqp.x, rtol=1e-5, atol=1e-5 * hi)


# -- regressions found by the random tests (kept as plain, deterministic cases) ----------------
FIVE_CABLES = [
    [1.5, 0.0, 1.5],
    [0.6180339887498949, 1.902113032590307, 2.0],
    [-1.6180339887498947, 1.1755705045849465, 1.5],
    [-1.6180339887498951, -1.175570504584946, 1.0],
    [0.46352549156242084, -1.4265847744427305, 1.0],
]


@pytest.mark.parametrize("limits", [(0.0, 9.80665), (0.0, 20.0), (0.0, 100.0), (1e-3, 9.80665)])
def test_regression_lp_with_zero_lower_limit_on_five_cables(limits: tuple[float, float]) -> None:
    # a feasible pose (margin 1.7 N for the first limits; min_norm finds it) must not be
    # reported infeasible by lp, and the optimum must be the exact vertex
    robot = Robot(
        anchors=FIVE_CABLES,
        cable=Cable(linear_density=1.0),
        tension_limits=limits,
        end_effector_mass=1.0,
    )
    pose = np.array([-0.8, -0.8, 0.0])
    expected = ref.reference_tension(robot, pose, "lp")
    assert expected.status == "ok" and not expected.ambiguous
    result = distribute(robot, pose, method="lp")
    assert result.status.tolist() == ["ok"]
    assert_allclose(
        np.sum(result.tensions[0]),
        expected.objective,
        rtol=0,
        atol=1e-9 * (1 + abs(expected.objective)),
    )
    assert_allclose(result.tensions[0], expected.tensions, rtol=TENSION_RTOL, atol=TENSION_ATOL)
