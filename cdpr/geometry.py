"""Straight-line cable geometry (seed eq. 1 and 4), vectorised over poses and cables."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from cdpr.robot import Robot
from cdpr.types import FloatArray

# A pose closer than this to an anchor has no defined cable direction.
ANCHOR_CLEARANCE = 1e-9
# Cables closer to vertical than this (horizontal span, m) hang straight down.
VERTICAL_SPAN = 1e-9


def as_poses(poses: ArrayLike) -> FloatArray:
    """Normalise a single pose (3,) or a batch (n, 3) to a float (n, 3) array.

    Non-finite values are kept (they become the status ``invalid`` downstream).
    """
    try:
        array = np.asarray(poses, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("`poses` must be an array of numbers of shape (3,) or (n, 3)") from None
    if array.ndim == 1 and array.shape[0] == 3:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"`poses` must have shape (3,) or (n, 3), got {array.shape}")
    return array


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``choices``, else a ValueError naming the argument."""
    if value not in choices:
        raise ValueError(f"`{name}` must be one of {list(choices)}, got {value!r}")
    return value


@dataclass(frozen=True)
class CableGeometry:
    """Cable chords for n poses and m cables.

    Attributes
    ----------
    poses : (n, 3) array, m
    dx, dy, dz : (n, m) arrays, m
        Components of l_i = A_i - P, from the end effector to the anchor.
    chord_length : (n, m) array, m
    horizontal_distance : (n, m) array, m
        d_i >= 0, horizontal span of cable i.
    valid : (n,) bool array
        Finite pose, not on an anchor.

    Derived on first use: ``height`` h_i = z_A - z_P, ``vectors`` (n, m, 3), ``unit`` (n, m, 3),
    u_i = l_i / |l_i| (the straight cable's pull on P), ``structure_matrix`` (n, 3, m) and
    ``horizontal_unit`` (n, m, 3), toward the anchor (zero where d_i = 0).
    """

    poses: FloatArray
    dx: FloatArray
    dy: FloatArray
    dz: FloatArray
    chord_length: FloatArray
    horizontal_distance: FloatArray
    valid: np.ndarray

    @property
    def height(self) -> FloatArray:
        return self.dz

    @cached_property
    def vectors(self) -> FloatArray:
        return np.stack([self.dx, self.dy, self.dz], axis=-1)

    @cached_property
    def _safe_chord(self) -> FloatArray:
        return np.where(self.chord_length > ANCHOR_CLEARANCE, self.chord_length, np.inf)

    @cached_property
    def unit(self) -> FloatArray:
        return self.vectors / self._safe_chord[..., None]

    @cached_property
    def structure_matrix(self) -> FloatArray:
        """(n, 3, m) structure matrix U = [u_1 ... u_m] per pose."""
        c = self._safe_chord
        return np.stack([self.dx / c, self.dy / c, self.dz / c], axis=1)

    @cached_property
    def horizontal_unit(self) -> FloatArray:
        d = np.where(self.horizontal_distance > 0.0, self.horizontal_distance, np.inf)
        return np.stack([self.dx / d, self.dy / d, np.zeros_like(d)], axis=-1)

    # The load the cables balance. A point mass: the force W, 3 equations, every cable at P.
    # A platform (cdpr.platform.geometry) adds the moments about its origin: 6 equations.
    @property
    def lever_arms(self) -> FloatArray | None:
        """(n, m, 3) arms R b_i from the platform's origin to each cable's end, m; None for a
        point mass."""
        return None

    @property
    def effector_points(self) -> FloatArray:
        """(n, m, 3) the world point where each cable ends, m: P for every cable here."""
        return np.broadcast_to(self.poses[:, None, :3], self.vectors.shape)

    def load(self, robot: Robot) -> FloatArray:
        """(n, k) the load the cables hold, W (k = 3: N)."""
        return np.broadcast_to(robot.wrench, (self.poses.shape[0], 3))

    def residual_moment(self, robot: Robot, forces: FloatArray) -> FloatArray:
        """(n,) |sum of the moments of the cable forces (n, m, 3) and of the load|, N m: zero
        for a point mass (NaN where a force is)."""
        return np.where(np.all(np.isfinite(forces), axis=(1, 2)), 0.0, np.nan)


def cable_geometry(robot: Robot, poses: ArrayLike) -> CableGeometry:
    """Chord vectors, lengths and directions of every cable at every pose."""
    points = as_poses(poses)
    finite = np.all(np.isfinite(points), axis=1)
    if not np.all(finite):
        points_safe = np.where(finite[:, None], points, 0.0)
    else:
        points_safe = points
    anchors = robot.anchors
    dx = anchors[:, 0] - points_safe[:, 0:1]
    dy = anchors[:, 1] - points_safe[:, 1:2]
    dz = anchors[:, 2] - points_safe[:, 2:3]
    return CableGeometry(poses=points, **chords(dx, dy, dz, finite))


def chords(dx: FloatArray, dy: FloatArray, dz: FloatArray, finite: np.ndarray) -> dict:
    """The chords' fields of a :class:`CableGeometry` from its (n, m) components and the
    (n,) finite poses: ``dx``, ``dy``, ``dz``, ``chord_length``, ``horizontal_distance``,
    ``valid``."""
    horizontal2 = dx * dx + dy * dy
    chord = np.sqrt(horizontal2 + dz * dz)
    return {
        "dx": dx,
        "dy": dy,
        "dz": dz,
        "chord_length": chord,
        "horizontal_distance": np.sqrt(horizontal2),
        "valid": finite & np.all(chord > ANCHOR_CLEARANCE, axis=1),
    }
