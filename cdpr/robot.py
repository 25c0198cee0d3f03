"""Robot configuration: frame anchors, cable properties, tension limits and payload.

A :class:`Robot` is immutable and validated on construction; every error message names the
field, the value and the bound. Units are SI throughout (m, N, kg, s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cdpr.types import FloatArray

STANDARD_GRAVITY = 9.80665

__all__ = ["STANDARD_GRAVITY", "Cable", "FloatArray", "Platform", "Robot", "finite_number"]


def finite_number(
    name: str, value: Any, *, minimum: float | None = None, strictly_positive: bool = False
) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"`{name}` must be finite, got {value!r}")
    if strictly_positive and number <= 0:
        raise ValueError(f"`{name}` must be > 0, got {number!r}")
    if minimum is not None and number < minimum:
        raise ValueError(f"`{name}` must be >= {minimum}, got {number!r}")
    return number


def _frozen_array(name: str, value: ArrayLike, shape: tuple[int | None, ...]) -> FloatArray:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be an array of numbers, got {value!r}") from None
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        wanted = " x ".join("m" if s is None else str(s) for s in shape)
        raise ValueError(f"`{name}` must have shape ({wanted}), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"`{name}` must contain only finite numbers")
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class Cable:
    """Properties of one cable.

    Parameters
    ----------
    linear_density : float, kg/m
        Mass per unit of unstrained length (rho). Zero gives a massless (straight) cable.
    axial_stiffness : float or None, N
        EA. ``None`` means inextensible (the seed paper's assumption).
    diameter : float or None, m
        Informational only.
    """

    linear_density: float
    axial_stiffness: float | None = None
    diameter: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "linear_density",
            finite_number("linear_density", self.linear_density, minimum=0.0),
        )
        if self.axial_stiffness is not None:
            object.__setattr__(
                self,
                "axial_stiffness",
                finite_number("axial_stiffness", self.axial_stiffness, strictly_positive=True),
            )
        if self.diameter is not None:
            object.__setattr__(
                self, "diameter", finite_number("diameter", self.diameter, strictly_positive=True)
            )

    def to_dict(self) -> dict[str, float | None]:
        return {
            "linear_density": self.linear_density,
            "axial_stiffness": self.axial_stiffness,
            "diameter": self.diameter,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Cable:
        return cls(
            linear_density=data["linear_density"],
            axial_stiffness=data.get("axial_stiffness"),
            diameter=data.get("diameter"),
        )


@dataclass(frozen=True, eq=False)
class Platform:
    """A rigid platform (6 DOF): where the cables attach and where its weight acts.

    Parameters
    ----------
    attachments : (m, 3) array, m
        b_i, the point of the platform where cable i attaches, in the platform frame.
    center_of_mass : (3,) array, m
        c, in the platform frame; the weight and the external force act there.

    The robot checks that ``attachments`` has one row per anchor.
    """

    attachments: FloatArray
    center_of_mass: FloatArray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "attachments", _frozen_array("attachments", self.attachments, (None, 3))
        )
        object.__setattr__(
            self, "center_of_mass", _frozen_array("center_of_mass", self.center_of_mass, (3,))
        )

    @property
    def is_point(self) -> bool:
        """Every attachment and the centre of mass at the origin: a point mass in effect."""
        return not (np.any(self.attachments) or np.any(self.center_of_mass))

    def to_dict(self) -> dict[str, Any]:
        return {
            "attachments": self.attachments.tolist(),
            "center_of_mass": self.center_of_mass.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Platform:
        return cls(
            attachments=data["attachments"],
            center_of_mass=data.get("center_of_mass", (0.0, 0.0, 0.0)),
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Platform):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(self.to_dict()))


@dataclass(frozen=True, eq=False)
class Robot:
    """A cable-driven parallel robot with a point-mass end effector (3 translational DOF).

    Parameters
    ----------
    anchors : (m, 3) array, m
        Cable exit points A_i on the frame, world frame (z up), m >= 3.
    cable : Cable
        Properties shared by every cable unless ``cable_overrides`` gives one for cable i.
    tension_limits : (2,) array, N
        [tau_min, tau_max] with 0 <= tau_min < tau_max.
    end_effector_mass : float, kg
    external_force : (3,) array, N
        Constant external force on the end effector, added to its weight.
    gravity : float, m/s^2
    cable_overrides : tuple of (Cable or None), length m, optional
        Per-cable properties; ``None`` entries use ``cable``.
    workspace_box : ((3,), (3,)) arrays, m, optional
        Axis-aligned box used for sampling the workspace.
    floor : float or None, m
        World z of the ground, below every anchor: poses and cables below it cannot be.
        ``None``: min(0, the lowest anchor, the bottom of the workspace box)
        (:func:`cdpr.reasons.floor_height`).
    name : str
    platform : Platform, optional
        A rigid platform (poses of 6 numbers: position and orientation); None for the point
        mass (poses of 3 numbers), the default. ``end_effector_mass`` is the platform's mass.
    """

    anchors: FloatArray
    cable: Cable
    tension_limits: FloatArray
    end_effector_mass: float
    external_force: FloatArray = field(default_factory=lambda: np.zeros(3))
    gravity: float = STANDARD_GRAVITY
    cable_overrides: tuple[Cable | None, ...] | None = None
    workspace_box: tuple[FloatArray, FloatArray] | None = None
    floor: float | None = None
    name: str = "robot"
    platform: Platform | None = None

    def __post_init__(self) -> None:
        anchors = _frozen_array("anchors", self.anchors, (None, 3))
        if anchors.shape[0] < 3:
            raise ValueError(
                f"`anchors` must have at least 3 rows (cables), got {anchors.shape[0]}"
            )
        distances = np.linalg.norm(anchors[:, None, :] - anchors[None, :, :], axis=-1)
        np.fill_diagonal(distances, np.inf)
        if np.min(distances) < 1e-9:
            where = np.unravel_index(np.argmin(distances), distances.shape)
            first, second = int(where[0]), int(where[1])
            raise ValueError(f"`anchors` {min(first, second)} and {max(first, second)} coincide")
        object.__setattr__(self, "anchors", anchors)
        if not isinstance(self.cable, Cable):
            raise ValueError(f"`cable` must be a Cable, got {type(self.cable).__name__}")
        limits = _frozen_array("tension_limits", self.tension_limits, (2,))
        if limits[0] < 0:
            raise ValueError(f"`tension_limits` minimum must be >= 0, got {limits[0]!r}")
        if limits[0] >= limits[1]:
            raise ValueError(
                f"`tension_limits` minimum must be < maximum, got [{limits[0]!r}, {limits[1]!r}]"
            )
        object.__setattr__(self, "tension_limits", limits)
        object.__setattr__(
            self,
            "end_effector_mass",
            finite_number("end_effector_mass", self.end_effector_mass, minimum=0.0),
        )
        object.__setattr__(
            self, "external_force", _frozen_array("external_force", self.external_force, (3,))
        )
        object.__setattr__(self, "gravity", finite_number("gravity", self.gravity, minimum=0.0))
        if self.cable_overrides is not None:
            overrides = tuple(self.cable_overrides)
            if len(overrides) != anchors.shape[0]:
                raise ValueError(
                    f"`cable_overrides` must have one entry per cable ({anchors.shape[0]}), "
                    f"got {len(overrides)}"
                )
            for i, item in enumerate(overrides):
                if item is not None and not isinstance(item, Cable):
                    raise ValueError(f"`cable_overrides[{i}]` must be a Cable or None")
            object.__setattr__(self, "cable_overrides", overrides)
        if self.workspace_box is not None:
            try:
                low_raw, high_raw = self.workspace_box
            except (TypeError, ValueError):
                raise ValueError("`workspace_box` must be a pair (min, max) of 3-vectors") from None
            low = _frozen_array("workspace_box.min", low_raw, (3,))
            high = _frozen_array("workspace_box.max", high_raw, (3,))
            if np.any(low >= high):
                raise ValueError("`workspace_box.min` must be < `workspace_box.max` on every axis")
            object.__setattr__(self, "workspace_box", (low, high))
        if self.floor is not None:
            floor = finite_number("floor", self.floor)
            if floor >= anchors[:, 2].min():
                raise ValueError(
                    f"`floor` must be below every anchor (the lowest is at z = "
                    f"{anchors[:, 2].min():g} m), got {floor!r}"
                )
            object.__setattr__(self, "floor", floor)
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("`name` must be a non-empty string")
        if self.platform is not None:
            if not isinstance(self.platform, Platform):
                raise ValueError(
                    f"`platform` must be a Platform or None, got {type(self.platform).__name__}"
                )
            if self.platform.attachments.shape[0] != anchors.shape[0]:
                raise ValueError(
                    f"`platform.attachments` must have one row per anchor ({anchors.shape[0]}), "
                    f"got {self.platform.attachments.shape[0]}"
                )

    # -- derived quantities -------------------------------------------------------------
    @property
    def n_cables(self) -> int:
        return int(self.anchors.shape[0])

    @property
    def pose_size(self) -> int:
        """Numbers per pose: 3 (x, y, z) for a point mass, 6 (and roll, pitch, yaw) for a
        platform."""
        return 3 if self.platform is None else 6

    @property
    def cables(self) -> tuple[Cable, ...]:
        """The m cables with overrides applied."""
        if self.cable_overrides is None:
            return (self.cable,) * self.n_cables
        return tuple(c if c is not None else self.cable for c in self.cable_overrides)

    @property
    def linear_density(self) -> FloatArray:
        """(m,) kg/m."""
        return np.array([c.linear_density for c in self.cables])

    @property
    def weight_per_length(self) -> FloatArray:
        """(m,) N/m, w = rho g."""
        return self.linear_density * self.gravity

    @property
    def inverse_stiffness(self) -> FloatArray:
        """(m,) 1/N; 1/EA, zero for an inextensible cable."""
        return np.array(
            [0.0 if c.axial_stiffness is None else 1.0 / c.axial_stiffness for c in self.cables]
        )

    @property
    def is_elastic(self) -> bool:
        return any(c.axial_stiffness is not None for c in self.cables)

    @property
    def wrench(self) -> FloatArray:
        """(3,) N: the external load on the end effector, W = (0, 0, -M g) + F_ext."""
        return np.array([0.0, 0.0, -self.end_effector_mass * self.gravity]) + self.external_force

    def with_changes(self, **changes: Any) -> Robot:
        """A new validated robot with some fields replaced."""
        return replace(self, **changes)

    # -- interchange --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description; ``Robot.from_dict(r.to_dict())`` rebuilds an equal robot.

        ``platform`` and ``floor`` are present only when set (older descriptions stay as they
        were)."""
        out: dict[str, Any] = {
            "name": self.name,
            "anchors": self.anchors.tolist(),
            "cable": self.cable.to_dict(),
            "cable_overrides": None
            if self.cable_overrides is None
            else [None if c is None else c.to_dict() for c in self.cable_overrides],
            "tension_limits": self.tension_limits.tolist(),
            "end_effector_mass": self.end_effector_mass,
            "external_force": self.external_force.tolist(),
            "gravity": self.gravity,
            "workspace_box": None
            if self.workspace_box is None
            else {"min": self.workspace_box[0].tolist(), "max": self.workspace_box[1].tolist()},
        }
        if self.platform is not None:
            out["platform"] = self.platform.to_dict()
        if self.floor is not None:
            out["floor"] = self.floor
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Robot:
        box = data.get("workspace_box")
        overrides = data.get("cable_overrides")
        platform = data.get("platform")
        return cls(
            name=data.get("name", "robot"),
            anchors=data["anchors"],
            cable=Cable.from_dict(data["cable"]),
            cable_overrides=None
            if overrides is None
            else tuple(None if c is None else Cable.from_dict(c) for c in overrides),
            tension_limits=data["tension_limits"],
            end_effector_mass=data["end_effector_mass"],
            external_force=data.get("external_force", (0.0, 0.0, 0.0)),
            gravity=data.get("gravity", STANDARD_GRAVITY),
            workspace_box=None if box is None else (box["min"], box["max"]),
            platform=None if platform is None else Platform.from_dict(platform),
            floor=data.get("floor"),
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Robot):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(self.to_dict()))
