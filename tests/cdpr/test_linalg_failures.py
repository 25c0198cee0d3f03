"""A linear-algebra failure of one pose (a NaN reaching an SVD) is that pose's status, never an
exception for the batch (issues 23/24)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace

import numpy as np
import pytest

from cdpr import coupled
from cdpr.bounded import full_rank_rows
from cdpr.robot import Cable, Robot
from cdpr.statics import inverse_kinematics

# Twelve anchors on the top of a 4 m box: a redundant robot, solved pose by pose (HiGHS).
_ANGLES = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
ROBOT = Robot(
    anchors=np.column_stack([3.0 * np.cos(_ANGLES), 2.5 * np.sin(_ANGLES), np.full(12, 4.0)]),
    cable=Cable(linear_density=0.5),
    tension_limits=np.array([5.0, 2000.0]),
    end_effector_mass=20.0,
    name="twelve",
)
POSES = np.array([[0.0, 0.0, 1.5], [0.4, -0.3, 2.0], [-0.5, 0.2, 1.0]])
POISONED = 1  # the pose whose linearisation is made non-finite


def test_full_rank_rows_fails_only_the_non_finite_matrix() -> None:
    rng = np.random.default_rng(0)
    stack = rng.normal(size=(4, 3, 21))
    stack[1, 2, 5] = np.nan
    stack[3, 0, 0] = np.inf
    # numpy's SVD raises "SVD did not converge" for the whole stack here.
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.svd(stack, compute_uv=False)
    assert full_rank_rows(stack).tolist() == [True, False, True, False]
    assert full_rank_rows(np.full((2, 3, 4), np.nan)).tolist() == [False, False]


def poison_linearisation(monkeypatch: pytest.MonkeyPatch) -> None:
    """The coupled linearisation of pose POISONED of ROBOT gets a NaN in its equilibrium matrix,
    as a catenary that overflows would give; the other poses are untouched."""
    original = coupled._Coupled.linearise
    target = np.hypot(*(ROBOT.anchors[0, :2] - POSES[POISONED, :2]))

    def linearise(self: coupled._Coupled, idx: np.ndarray, H: np.ndarray) -> coupled._Linearisation:
        lin = original(self, idx, H)
        hit = np.isclose(self.d[idx, 0], target, rtol=0.0, atol=1e-12)
        if np.any(hit):
            matrix = lin.matrix.copy()
            matrix[hit, 2, 0] = np.nan
            lin = replace(lin, matrix=matrix)
        return lin

    monkeypatch.setattr(coupled._Coupled, "linearise", linearise)


def test_full_rank_rows_when_lapack_fails_on_a_finite_matrix(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # LAPACK not converging on finite data fails that matrix only (an SVD that raises for any
    # stack holding the marked matrix stands in for it).
    real_svd = np.linalg.svd

    def svd(a: np.ndarray, **kwargs: bool) -> np.ndarray:
        if np.any(a == 7.0):
            raise np.linalg.LinAlgError("SVD did not converge")
        return np.asarray(real_svd(a, **kwargs))

    monkeypatch.setattr(np.linalg, "svd", svd)
    stack = np.random.default_rng(1).normal(size=(3, 3, 12))
    stack[2, 1, 1] = 7.0
    assert full_rank_rows(stack).tolist() == [True, True, False]


@pytest.fixture
def poisoned_linearisation(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    poison_linearisation(monkeypatch)
    yield


def test_coupled_pose_with_a_nan_linearisation_is_not_converged_the_others_solved(
    poisoned_linearisation: None,
) -> None:
    result = inverse_kinematics(ROBOT, POSES, cable_model="catenary", statics="coupled")
    assert result.status[POISONED] == "not_converged"
    assert np.all(np.isnan(result.cable_length[POISONED]))
    others = np.arange(len(POSES)) != POISONED
    assert np.all(result.status[others] == "ok")
    alone = inverse_kinematics(ROBOT, POSES[others], cable_model="catenary", statics="coupled")
    np.testing.assert_allclose(result.cable_length[others], alone.cable_length, rtol=0, atol=0)


def test_unpoisoned_poses_are_all_solved() -> None:
    # The poses are solvable: the status above comes from the NaN, not from the pose.
    result = inverse_kinematics(ROBOT, POSES, cable_model="catenary", statics="coupled")
    assert np.all(result.status == "ok")
