"""The core's one feasible-point sampler (cdpr.sampling) and its grids (cdpr.grid): chunks,
progress and cancellation, bounded batches, grid shapes and refinement.

The grid-refinement tests were the dataset job's (tests/service/test_datasets.py) before the
job's engine moved into the core; they drive the sampler with a fake solver whose feasible set
is a chosen function of the points.
"""

from __future__ import annotations

import itertools
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from cdpr import grid, presets, sampling
from cdpr.grid import grid_points
from cdpr.sampling import BATCH, feasible_chunks
from cdpr.statics import inverse_kinematics
from cdpr.workspace import probe_grid, sample_workspace

UNIT_BOX = (np.zeros(3), np.ones(3))


# -- chunks ------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["uniform", "sobol", "grid"])
def test_chunks_concatenate_to_the_sample_and_carry_the_fields_asked_for(method: str) -> None:
    robot = presets.paper()
    box = ((-3.9, -3.9, 0.0), (3.9, 3.9, 3.9))  # partly infeasible: several batches
    chunks = list(
        feasible_chunks(
            robot, 300, box=box, sampling=method, seed=4, fields=("sag_length",), batch=128
        )
    )
    assert len(chunks) > 1 and all(c.points.shape[0] <= 128 for c in chunks)
    assert all(set(c.columns) == {"poses", "sag_length"} for c in chunks)
    whole = sample_workspace(robot, 300, box=box, sampling=method, seed=4)
    assert_array_equal(np.concatenate([c.points for c in chunks]), whole.points)
    assert_array_equal(
        np.concatenate([c.columns["sag_length"] for c in chunks]), whole.ik.sag_length
    )
    assert chunks[-1].candidates == whole.n_candidates
    assert chunks[-1].solved >= chunks[-1].candidates >= 300
    # Counts only grow, chunk by chunk.
    assert all(a.solved <= b.solved for a, b in itertools.pairwise(chunks))


@pytest.mark.parametrize("method", ["uniform", "sobol"])
def test_the_batch_size_does_not_change_a_stream_sample(method: str) -> None:
    # One seeded stream: batches only cut it differently.
    robot = presets.paper()
    box = ((-3.9, -3.9, 0.0), (3.9, 3.9, 3.9))
    small = list(feasible_chunks(robot, 200, box=box, sampling=method, seed=2, batch=64))
    large = list(feasible_chunks(robot, 200, box=box, sampling=method, seed=2))
    assert len(small) > len(large) == 1
    assert_array_equal(np.concatenate([c.points for c in small]), large[0].points)
    assert small[-1].candidates == large[0].candidates
    assert small[-1].solved <= large[0].solved + 64


def test_progress_is_reported_per_batch_and_raising_from_it_cancels() -> None:
    robot = presets.paper()
    reports: list[tuple[int, float]] = []
    sample_workspace(robot, 500, sampling="uniform", seed=1, progress=lambda *r: reports.append(r))
    assert reports[-1] == (500, 1.0)
    assert [done for done, _ in reports] == sorted(done for done, _ in reports)

    class Stop(Exception):
        pass

    def stop_at_the_second(done: int, fraction: float) -> None:
        stops.append(done)
        if len(stops) == 2:  # the first batch was handed out: now the caller cancels
            raise Stop

    stops: list[int] = []
    chunks = feasible_chunks(
        robot, 200_000, sampling="uniform", seed=1, progress=stop_at_the_second, batch=1024
    )
    taken = []
    with pytest.raises(Stop):
        for chunk in chunks:
            taken.append(chunk)
    assert len(taken) == 1 and 0 < taken[0].points.shape[0] <= 1024


def test_arguments_are_checked_at_the_call_not_at_the_first_chunk() -> None:
    robot = presets.paper()
    for kwargs, name in [
        ({"n": 0}, "n"),
        ({"sampling": "halton"}, "sampling"),
        ({"fields": ("sag",)}, "fields"),
        ({"batch": 0}, "batch"),
        ({"statics": "exact"}, "statics"),
        ({"box": ((0, 0, 1), (0, 1, 2))}, "box"),
    ]:
        arguments: dict[str, Any] = {"n": 5, "seed": 0, **kwargs}
        with pytest.raises(ValueError, match=name):
            feasible_chunks(robot, **arguments)


@pytest.mark.parametrize("method", ["uniform", "sobol", "grid"])
def test_a_box_without_feasible_points_is_a_value_error_saying_how_many_were_tried(
    method: str,
) -> None:
    box = ((3.9, 3.9, 0.0), (3.99, 3.99, 0.05))  # under an anchor, on the floor
    with pytest.raises(ValueError, match=r"too few feasible points|grid"):
        sample_workspace(presets.paper(), 50, box=box, sampling=method, seed=0)


# -- grids -------------------------------------------------------------------------------------
def test_grid_shapes_share_the_budget_and_nodes_come_by_index() -> None:
    assert grid.shape_for(np.array([4.0, 4.0, 1e-6]), 1000) == (23, 23, 2)
    assert grid.shape_for(np.array([4.0, 1e-9, 1e-6]), 1000) == (250, 2, 2)
    assert grid.shape_for(np.array([1e-300, 1e-300, 1e-300]), 1000) == (10, 10, 10)
    # A box that is not thin: the shape of before (per axis extent / cbrt(volume / budget)).
    extent = np.array([7.0, 7.0, 2.8])
    old = tuple(int(max(2, np.ceil(v))) for v in extent / np.cbrt(np.prod(extent) / 5000))
    assert grid.shape_for(extent, 5000) == old
    for budget in (10.0, 5e5, 1e12):
        shape, at_limit = grid.capped_shape(extent, budget, 100_000)
        assert np.prod(shape) <= 100_000 and at_limit == (budget >= 1e5)
    low, high = np.array([-1.0, 0.0, 0.5]), np.array([1.0, 3.0, 0.75])
    shape = (5, 1, 7)
    values = grid.axes(low, high, shape)
    whole = grid_points((low, high), shape)
    np.testing.assert_array_equal(grid.nodes(values, shape, 0, 35), whole)
    np.testing.assert_array_equal(grid.nodes(values, shape, 8, 19), whole[8:19])


def test_a_thin_box_gets_a_grid_in_its_plane_without_millions_of_nodes(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A box 1 µm high: spacing the nodes alike on the three axes gave 5 million nodes (15 s in
    # the core's old sampler) for these 1,000 points; now z gets its two ends (23 x 23 x 2).
    calls: list[int] = []

    def counted(robot: Any, poses: np.ndarray, **options: Any) -> Any:
        calls.append(len(poses))
        return inverse_kinematics(robot, poses, **options)

    monkeypatch.setattr(sampling, "inverse_kinematics", counted)
    box = ((-2.0, -2.0, 1.0), (2.0, 2.0, 1.000001))
    sample = sample_workspace(presets.paper(), 1000, box=box, sampling="grid")
    assert sample.n_candidates == sum(calls) == 23 * 23 * 2
    assert len(np.unique(sample.points[:, 0])) == len(np.unique(sample.points[:, 1])) == 23
    assert set(np.unique(sample.points[:, 2]).tolist()) <= {1.0, 1.000001}


def _fake_solver(
    monkeypatch: pytest.MonkeyPatch, feasible: Any, calls: list[tuple[int, int, bool]]
) -> None:
    """Solve with status ``ok`` where ``feasible(points)``; record per call the poses, how many
    are ok and whether it starts a grid (at the box's lower corner, 0)."""

    def solve(robot: Any, points: np.ndarray, **options: Any) -> Any:
        ok = np.asarray(feasible(points), dtype=bool)
        calls.append((len(points), int(ok.sum()), not points[0].any()))
        return SimpleNamespace(poses=points, ok=ok, sag_length=points[:, :1] * 2.0)

    monkeypatch.setattr(sampling, "inverse_kinematics", solve)


def _grid_sample(total: int, batch: int = BATCH) -> tuple[np.ndarray, np.ndarray, int]:
    chunks = list(
        feasible_chunks(
            presets.paper(),
            total,
            box=UNIT_BOX,
            sampling="grid",
            fields=("sag_length",),
            batch=batch,
        )
    )
    return (
        np.concatenate([c.points for c in chunks]),
        np.concatenate([c.columns["sag_length"] for c in chunks]),
        chunks[-1].solved,
    )


def test_grid_refinement_stops_at_the_cap_with_a_clear_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # 0.2 % of the box feasible (a ball): refining by the fraction seen asked for 1.2 million
    # nodes (total / fraction), about 600 times the points; the cap is 32 per point (at least
    # 65,536), and then the sampler refuses, saying so.
    centre = np.full(3, 4 / 9)  # a node of the first grid (10 x 10 x 10)
    calls: list[tuple[int, int, bool]] = []
    _fake_solver(monkeypatch, lambda p: np.linalg.norm(p - centre, axis=1) < 0.078, calls)
    with pytest.raises(ValueError, match=r"more than 65536 nodes .*32 per point"):
        _grid_sample(1000)
    assert sum(n for n, _, _ in calls) <= 1000 + 65_536
    assert max(n for n, _, _ in calls) <= BATCH


def test_a_grid_with_far_too_many_feasible_nodes_is_left_for_a_coarser_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Coarse grids see 1 % of the box feasible, fine ones (spacing < 0.04) 20 %: refining by
    # the fraction seen jumps to a grid with 13 times the feasible nodes needed. A pass holds
    # at most 4 per point (and a batch), else it is abandoned for a coarser grid.
    batch = 1024
    calls: list[tuple[int, int, bool]] = []

    def feasible(points: np.ndarray) -> np.ndarray:
        z = np.unique(points[:, 2])
        fine = len(z) > 1 and float(np.min(np.diff(z))) < 0.04
        if fine:
            return np.asarray(points[:, 0] < 0.2)
        return np.asarray((points[:, 0] < 0.01) & (points[:, 1] < 0.01))

    _fake_solver(monkeypatch, feasible, calls)
    total = 1000
    points, sag, tried = _grid_sample(total, batch=batch)
    assert points.shape == (total, 3) and np.all(points[:, 0] < 0.2)
    assert_allclose(sag[:, 0], 2 * points[:, 0], rtol=0, atol=0)
    assert tried == sum(n for n, _, _ in calls)
    # Feasible nodes of one pass held at once: 4 per point and a batch, and the batch solved.
    held, most, passes = 0, 0, 0
    for _, ok, start in calls:
        held = ok if start else held + ok
        most, passes = max(most, held), passes + start
    assert most <= 4 * total + 2 * batch
    assert passes >= 3  # coarse, too fine (abandoned), ..., the one taken


def test_the_probe_grid_judges_whether_the_cap_can_be_enough() -> None:
    robot = presets.paper()
    corner = (np.array([3.9, 3.9, 0.0]), np.array([3.99, 3.99, 0.05]))
    hopeless = probe_grid(robot, 1000, box=corner)
    assert not hopeless.may_suffice and hopeless.feasible == 0
    assert hopeless.cap == grid.cap(1000) == 65_536
    assert hopeless.nodes == np.prod(grid.shape_for(corner[1] - corner[0], grid.PROBE_NODES))
    fine = probe_grid(robot, 1000)
    assert fine.may_suffice and fine.feasible > 0.9 * fine.nodes
    # What it counts is what is_feasible says of the probe's nodes.
    low, high = robot.workspace_box  # type: ignore[misc]
    shape = grid.shape_for(high - low, grid.PROBE_NODES)
    nodes = grid.grid_points((low, high), shape)
    assert fine.nodes == len(nodes)
    assert fine.feasible == int(inverse_kinematics(robot, nodes).ok.sum())
