"""What a sag surrogate's rule base predicts, and how its outputs become a sag.

A sag surrogate of a robot with m cables maps the end effector's position (x, y, z) to the sag
of every cable (unstrained length minus chord, m). Its rule base can learn the sag itself (the
seed's target, ``"sag"``: no :class:`HorizontalForce` attached, :attr:`ANFIS.target_` None) or,
with :class:`HorizontalForce` (``"horizontal_force"``), the natural logarithm of each cable's
horizontal force, ln(H_i / 1 N). The sag then follows from the physics:

1. ``H = exp(output)``, per cable;
2. projected onto the statics of the data at the pose (``statics``): the smallest relative
   change of H (weights H_i^2) that makes the forces of the cables balance the load W exactly,
   ``sum_i H_i l_i / d_i = -W`` (``decoupled``, the seed's statics: chord directions, linear
   in H, one solve) or ``sum_i H_i e_i = -W_xy, sum_i (V_i - w_i L0_i) = -W_z`` (``coupled``,
   the catenaries' own directions, Gauss-Newton with the catenary's derivatives), with every
   cable's tension kept at or above 90 % of the robot's lower limit (``minimum_tension``:
   H_i >= 0.9 tau_min d_i / |l_i|, the cables that would fall below it held there and the
   others moved: the tensions stay on the feasible segment of the equilibrium);
3. the unstrained length L0_i of the catenary with that H through the cable's exact ends
   (:func:`cdpr.catenary.solve_given_horizontal`, closed form for inextensible cables), and the
   sag L0_i - |A_i - P|.

Why: with the least-sum (``lp``) tension distribution the optimum switches vertex across the
workspace, and a cable's tension and sag jump there (from 80 N and 19 mm to hundreds of newtons
and under 1 mm for the ``paper`` robot). A smooth model averages across the jump; averaged sags
are no equilibrium, so the effector moves (8 to 10 mm along the seed's paths), while an
averaged tension vector projected onto the equilibrium is one: the lengths it implies hold the
effector at the pose to the accuracy of the statics itself (docs/benchmarks.md, "Surrogates at
the end effector"). The sag is never negative for inextensible cables (L0 >= chord).

The geometry the physics needs (anchors, weight per length, 1/EA of every cable, the load) is
the robot's the data were made for, stored with the target, so a model predicts the same sag
whatever robot revision it is later used with (as a sag model's rule base does).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr.catenary import horizontal_derivatives, solve_given_horizontal
from cdpr.options import STATICS
from cdpr.types import FloatArray

TARGETS = ("sag", "horizontal_force")

KIND = "horizontal_force"
# Below this horizontal span a cable is taken as vertical (cdpr.statics.VERTICAL_SPAN).
_SPAN_FLOOR = 1e-9
# The bracket of the sag -> H inversion, in units of w d (the weight of the span).
_BRACKET = (1e-4, 1e10)
_BISECTIONS = 80
# Gauss-Newton steps of the coupled projection, and the residual (relative to |W|) that ends it.
_COUPLED_STEPS = 12
_COUPLED_TOLERANCE = 1e-11
_WEIGHT_POWER = 2.0


def _array(name: str, value: Any, shape: tuple[int, ...] | None = None) -> FloatArray:
    array = np.asarray(value, dtype=np.float64)
    if shape is not None and array.shape != shape:
        raise ValueError(f"`target.{name}` must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"`target.{name}` must be finite")
    return array


@dataclass(frozen=True)
class Geometry:
    """Per pose and cable: horizontal span d, height h of the anchor over P, chord, and the
    horizontal unit vector toward the anchor."""

    d: FloatArray
    h: FloatArray
    chord: FloatArray
    vectors: FloatArray  # (n, m, 3), A_i - P

    def take(self, rows: NDArray[np.intp]) -> Geometry:
        return Geometry(
            d=self.d[rows], h=self.h[rows], chord=self.chord[rows], vectors=self.vectors[rows]
        )


@dataclass(frozen=True)
class HorizontalForce:
    """The target ``"horizontal_force"``: outputs are ln(H_i / 1 N), sag by the physics above.

    Attributes
    ----------
    anchors : (m, 3) array, m
    weight_per_length : (m,) array, N/m
    inverse_stiffness : (m,) array, 1/N (0: inextensible)
    wrench : (3,) array, N, the load on the effector, (0, 0, -M g) + F_ext
    statics : {"decoupled", "coupled"}
        The statics of the data, onto whose equilibrium H is projected.
    minimum_tension : float, N
        The robot's lower tension limit; H is kept at or above 90 % of its horizontal part.
    """

    anchors: FloatArray
    weight_per_length: FloatArray
    inverse_stiffness: FloatArray
    wrench: FloatArray
    statics: str
    minimum_tension: float

    def __post_init__(self) -> None:
        anchors = _array("anchors", self.anchors)
        if anchors.ndim != 2 or anchors.shape[1] != 3 or anchors.shape[0] < 3:
            raise ValueError(f"`target.anchors` must be (m >= 3, 3), got {anchors.shape}")
        m = anchors.shape[0]
        object.__setattr__(self, "anchors", anchors)
        tension = float(self.minimum_tension)
        if not np.isfinite(tension) or tension < 0:
            raise ValueError(f"`target.minimum_tension` must be >= 0, got {self.minimum_tension!r}")
        object.__setattr__(self, "minimum_tension", tension)
        for name in ("weight_per_length", "inverse_stiffness"):
            value = _array(name, self.__getattribute__(name), (m,))
            if name == "inverse_stiffness" and np.any(value < 0):
                raise ValueError("`target.inverse_stiffness` must be >= 0")
            if name == "weight_per_length" and np.any(value <= 0):
                raise ValueError("`target.weight_per_length` must be > 0 (a cable that weighs)")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "wrench", _array("wrench", self.wrench, (3,)))
        if self.statics not in STATICS:
            raise ValueError(
                f"`target.statics` must be one of {list(STATICS)}, got {self.statics!r}"
            )

    @property
    def n_cables(self) -> int:
        return int(self.anchors.shape[0])

    # -- interchange ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": KIND,
            "output": "ln(H / 1 N)",
            "anchors": self.anchors.tolist(),
            "weight_per_length": self.weight_per_length.tolist(),
            "inverse_stiffness": self.inverse_stiffness.tolist(),
            "wrench": self.wrench.tolist(),
            "statics": self.statics,
            "minimum_tension": self.minimum_tension,
        }

    @classmethod
    def from_dict(cls, data: Any) -> HorizontalForce:
        if not isinstance(data, dict) or data.get("kind") != KIND:
            raise ValueError(f"`target.kind` must be {KIND!r}")
        try:
            return cls(
                anchors=np.asarray(data["anchors"], dtype=float),
                weight_per_length=np.asarray(data["weight_per_length"], dtype=float),
                inverse_stiffness=np.asarray(data["inverse_stiffness"], dtype=float),
                wrench=np.asarray(data["wrench"], dtype=float),
                statics=str(data["statics"]),
                minimum_tension=float(data["minimum_tension"]),
            )
        except KeyError as error:
            raise ValueError(f"`target` lacks {error}") from None
        except TypeError as error:
            raise ValueError(f"`target` cannot be read: {error}") from None

    # -- physics ----------------------------------------------------------------------------
    def geometry(self, X: FloatArray) -> Geometry:
        vectors = self.anchors[None, :, :] - X[:, None, :]
        d = np.hypot(vectors[..., 0], vectors[..., 1])
        return Geometry(
            d=d,
            h=vectors[..., 2],
            chord=np.sqrt(d * d + vectors[..., 2] ** 2),
            vectors=vectors,
        )

    def _lengths(self, H: FloatArray, g: Geometry) -> tuple[FloatArray, FloatArray]:
        """(V, L0) of catenaries with horizontal force H over the geometry's spans."""
        solved = solve_given_horizontal(
            H, np.maximum(g.d, _SPAN_FLOOR), g.h, self.weight_per_length, self.inverse_stiffness
        )
        return solved.vertical_force, solved.cable_length

    def horizontal_force(self, X: ArrayLike, sag: ArrayLike) -> FloatArray:
        """H (n, m) of the catenaries whose unstrained length is chord + ``sag`` (bisection in
        ln H; L0 decreases as H grows). ValueError where a cable is vertical or a sag is
        not finite."""
        points = np.asarray(X, dtype=np.float64)
        values = np.asarray(sag, dtype=np.float64)
        g = self.geometry(points)
        if values.shape != g.d.shape or not np.all(np.isfinite(values)):
            raise ValueError(f"`sag` must be finite with shape {g.d.shape}, got {values.shape}")
        if np.any(g.d <= _SPAN_FLOOR):
            raise ValueError("a training pose lies under an anchor (a vertical cable has H = 0)")
        length = g.chord + values
        span_weight = self.weight_per_length * g.d
        low = np.log(span_weight * _BRACKET[0])
        high = np.log(span_weight * _BRACKET[1])
        with np.errstate(all="ignore"):
            for _ in range(_BISECTIONS):
                middle = 0.5 * (low + high)
                _, L0 = self._lengths(np.exp(middle), g)
                too_long = ~(L0 <= length)  # H too small (NaN: not converged, go up)
                low = np.where(too_long, middle, low)
                high = np.where(too_long, high, middle)
        return np.exp(0.5 * (low + high))

    def lower_bound(self, g: Geometry) -> FloatArray:
        """(n, m) N: the least H a cable keeps, 90 % of the lower tension limit's horizontal
        part (at least 1 mN, so that H stays positive)."""
        d = np.maximum(g.d, _SPAN_FLOOR)
        return np.maximum(0.9 * self.minimum_tension, 1e-3) * d / np.maximum(g.chord, d)

    def project(self, X: FloatArray, H: FloatArray, g: Geometry | None = None) -> FloatArray:
        """H (n, m) moved onto the equilibrium of the statics at the poses X (see above)."""
        geometry = self.geometry(X) if g is None else g
        d = np.maximum(geometry.d, _SPAN_FLOOR)
        load = -self.wrench  # what the cables must supply
        low = self.lower_bound(geometry)
        H = np.maximum(H, low)
        with np.errstate(all="ignore"):
            if self.statics == "decoupled":
                # sum_i H_i l_i / d_i = -W: linear in H, one bounded step is exact
                A = (geometry.vectors / d[..., None]).transpose(0, 2, 1)  # (n, 3, m)
                residual = np.einsum("nkm,nm->nk", A, H) - load
                return self._step(A, H, residual, low)
            unit = geometry.vectors[..., :2] / d[..., None]  # (n, m, 2)
            scale = 1e-300 + float(np.linalg.norm(load))
            H = np.array(H, copy=True)
            rows = np.arange(H.shape[0])
            for _ in range(_COUPLED_STEPS):
                # Only the poses not yet in equilibrium take another step.
                sub = geometry.take(rows)
                Hs = H[rows]
                V, L0 = self._lengths(Hs, sub)
                residual = np.empty((rows.size, 3))
                residual[:, :2] = np.einsum("nm,nmk->nk", Hs, unit[rows]) - load[:2]
                residual[:, 2] = np.sum(V - self.weight_per_length * L0, axis=1) - load[2]
                going = np.max(np.abs(residual), axis=1) > _COUPLED_TOLERANCE * scale
                if not np.any(going):
                    break
                rows, Hs, residual = rows[going], Hs[going], residual[going]
                dV, dL0 = horizontal_derivatives(
                    Hs,
                    V[going],
                    L0[going],
                    np.broadcast_to(self.weight_per_length, Hs.shape),
                    np.broadcast_to(self.inverse_stiffness, Hs.shape),
                )
                J = np.empty((rows.size, 3, H.shape[1]))
                J[:, :2, :] = unit[rows].transpose(0, 2, 1)
                J[:, 2, :] = dV - self.weight_per_length * dL0
                H[rows] = self._step(J, Hs, residual, low[rows])
        return H

    @staticmethod
    def _step(J: FloatArray, H: FloatArray, residual: FloatArray, low: FloatArray) -> FloatArray:
        """The least relative change dH (weights D = diag(H^2)) with J dH = -residual, cables
        that would fall below ``low`` held there (an active set: at most m rounds); a pose
        whose system is singular keeps its clipped H."""
        n, m = H.shape
        fixed = np.zeros((n, m), dtype=bool)
        moved = H
        for _ in range(m):
            move_fixed = np.where(fixed, low - H, 0.0)
            rhs = -residual - np.einsum("nkm,nm->nk", J, move_fixed)
            D = np.where(fixed, 0.0, H**_WEIGHT_POWER)
            normal = np.einsum("nkm,nm,njm->nkj", J, D, J)
            ok = np.isfinite(normal).all(axis=(1, 2)) & np.isfinite(rhs).all(axis=1)
            safe = np.where(ok[:, None, None], normal, np.eye(3))
            ok &= np.abs(np.linalg.det(safe)) > 1e-300
            solved = np.zeros_like(rhs)
            if np.any(ok):
                solved[ok] = np.linalg.solve(safe[ok], rhs[ok][..., None])[..., 0]
            step = move_fixed + D * np.einsum("nkm,nk->nm", J, solved)
            moved = np.where(ok[:, None] & np.isfinite(step), H + step, H)
            below = ~fixed & (moved < low)
            if not np.any(below):
                break
            fixed |= below
        return np.maximum(moved, low)

    def sag(self, X: ArrayLike, outputs: ArrayLike) -> FloatArray:
        """The sag (n, m), m, that rule-base outputs ln H (n, m) at poses X (n, 3) imply."""
        points = np.asarray(X, dtype=np.float64)
        raw = np.asarray(outputs, dtype=np.float64)
        g = self.geometry(points)
        with np.errstate(over="ignore"):
            H = np.exp(np.minimum(raw, 700.0))
        H = self.project(points, H, g)
        _, L0 = self._lengths(H, g)
        sag = L0 - g.chord
        if not np.any(self.inverse_stiffness):
            sag = np.maximum(sag, 0.0)  # rounding only: L0 >= chord for an inextensible cable
        return sag
