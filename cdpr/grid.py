"""Regular grids of a box, made from node indices: shapes for a node budget, nodes by index.

A grid of ``budget`` nodes spaces its nodes alike on every axis. An axis too thin for two
nodes at that spacing (a box 1 µm high) gets two, its ends, and the budget goes to the other
axes, so that a thin box gets a fine grid in its plane instead of millions of nodes. A grid
sampled for n feasible points is capped at :data:`MAX_NODES_PER_POINT` nodes per point (at
least :data:`MIN_NODES`). Nodes are made batch by batch from their indices (:func:`nodes`), so
no grid is ever held whole; :func:`grid_points` is the whole grid, for small grids (figures).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from cdpr.types import FloatArray

MAX_NODES_PER_POINT = 32
MIN_NODES = 65_536  # the cap of a small sample: one batch of the sampler
PROBE_NODES = 1000  # the probe grid that judges whether the cap can be enough

Shape = tuple[int, int, int]


def cap(total: int) -> int:
    """The most nodes a grid for ``total`` feasible points may have."""
    return max(MAX_NODES_PER_POINT * total, MIN_NODES)


def shape_for(extent: FloatArray, budget: float) -> Shape:
    """Nodes per axis of a grid of about ``budget`` nodes (at least 2 per axis).

    With ``n`` axes sharing the spacing ``s``, axis ``i`` gets ``extent[i] / s`` nodes and
    ``s**n = prod(extent) / budget``; the thinnest axis under 2 nodes is given 2 (dividing the
    budget of the others by 2) until every axis left has at least 2. Computed in logarithms:
    extents may be anything above 0.
    """
    counts = [2, 2, 2]
    active = [0, 1, 2]
    logs = [math.log(float(e)) for e in extent]
    while active:
        remaining = max(budget / 2 ** (3 - len(active)), 1.0)
        log_spacing = (sum(logs[i] for i in active) - math.log(remaining)) / len(active)
        shares = {i: math.exp(logs[i] - log_spacing) for i in active}
        thinnest = min(active, key=lambda i: shares[i])
        if shares[thinnest] >= 2:
            for i in active:  # (a share of 10 computed as 10.000000000002 is 10)
                counts[i] = math.ceil(shares[i] * (1 - 1e-12))
            break
        active.remove(thinnest)
    return counts[0], counts[1], counts[2]


def capped_shape(extent: FloatArray, budget: float, limit: int) -> tuple[Shape, bool]:
    """:func:`shape_for` of ``budget``, shrunk until it has at most ``limit`` nodes; and
    whether it is the largest grid allowed (the budget reached the limit)."""
    at_limit = budget >= limit
    shape = shape_for(extent, min(budget, limit))
    while math.prod(shape) > limit and budget > 8:  # ceil rounded it over: shrink a little
        at_limit = True
        budget = 0.999 * min(budget, limit) * limit / math.prod(shape)
        shape = shape_for(extent, budget)
    return shape, at_limit


def axes(low: FloatArray, high: FloatArray, shape: Shape) -> list[FloatArray]:
    """The node coordinates of every axis: the ends included, the middle for a single node."""
    return [
        np.linspace(low[i], high[i], shape[i])
        if shape[i] > 1
        else np.array([0.5 * (low[i] + high[i])])
        for i in range(3)
    ]


def nodes(axis_values: list[FloatArray], shape: Shape, start: int, stop: int) -> FloatArray:
    """Nodes ``start .. stop - 1`` of the grid in C order (the last axis fastest), (n, 3):
    row ``i`` is row ``start + i`` of ``grid_points(box, shape)``."""
    index = np.unravel_index(np.arange(start, stop, dtype=np.int64), shape)
    return np.column_stack([values[i] for values, i in zip(axis_values, index, strict=True)])


def grid_points(box: tuple[ArrayLike, ArrayLike], shape: tuple[int, int, int]) -> FloatArray:
    """(nx ny nz, 3) points of a regular grid over the box, corners included, in C order."""
    low, high = (np.asarray(b, dtype=np.float64) for b in box)
    if len(shape) != 3 or any(int(s) < 1 for s in shape):
        raise ValueError(f"`shape` must be three counts >= 1, got {shape!r}")
    counts = (int(shape[0]), int(shape[1]), int(shape[2]))
    return nodes(axes(low, high, counts), counts, 0, math.prod(counts))
