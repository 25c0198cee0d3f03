"""How inverse kinematics is solved: one validated options value, and one table of tension methods.

:class:`IKOptions` holds the three choices every solve makes (``cable_model``, ``tension_method``,
``statics``). The core's one set of defaults is here: :data:`DEFAULT_CABLE_MODEL`,
:data:`DEFAULT_TENSION_METHOD`, :data:`DEFAULT_STATICS` (``catenary``, ``lp``, ``decoupled``: the
seed paper's method), also as :data:`DEFAULTS` (by keyword, for the service and the command line)
and :data:`DEFAULT` (an :class:`IKOptions`). The public functions (``inverse_kinematics``,
``is_feasible``, ``sample_workspace``, ``evaluate``, ``plots.workspace``, ``trajectory.solve``, the
positioning) take the three as keywords, None meaning the default, and resolve them here once:
:meth:`IKOptions.of`.

:data:`METHODS` maps each tension method to what it minimises (:class:`TensionMethod`); the
straight model (:mod:`cdpr.tension`), the coupled statics (:mod:`cdpr.coupled`) and its SLSQP
fallback read the objective from there instead of testing the method's name.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TypedDict

import numpy as np

from cdpr.geometry import check_choice
from cdpr.types import FloatArray

CABLE_MODELS = ("straight", "catenary")
STATICS = ("decoupled", "coupled")

DEFAULT_CABLE_MODEL = "catenary"
DEFAULT_TENSION_METHOD = "lp"
DEFAULT_STATICS = "decoupled"
DEFAULTS: Mapping[str, str] = MappingProxyType(
    {
        "cable_model": DEFAULT_CABLE_MODEL,
        "tension_method": DEFAULT_TENSION_METHOD,
        "statics": DEFAULT_STATICS,
    }
)


@dataclass(frozen=True)
class TensionMethod:
    """What a tension method minimises over the end-effector tensions t (m,), N.

    Attributes
    ----------
    name : str
    linear : bool
        Minimise the sum of the tensions, ties broken by the least norm (``lp``); else the
        quadratic 1/2 |t - c|^2.
    centred : bool
        The quadratic's centre c is the middle of the tension limits (``closed_form``), else 0.
    pott_closed_form : bool
        The straight model uses Pott's improved closed form (a heuristic for the quadratic),
        not the bounded solver.
    """

    name: str
    linear: bool
    centred: bool
    pott_closed_form: bool

    def costs(
        self, offset: FloatArray, slope: FloatArray, middle: float
    ) -> tuple[FloatArray | None, FloatArray, FloatArray]:
        """``(linear_cost, quad_offset, quad_scale)`` of a :class:`cdpr.bounded.BoundedProblem`
        in unknowns x with tensions t = offset + slope x (straight: 0 + 1 x; coupled: the
        tensions linearised in the horizontal forces). ``middle``: of the tension limits, N."""
        linear_cost = slope if self.linear else None
        quad_offset = offset - middle if self.centred else offset
        return linear_cost, quad_offset, slope

    def objective(
        self, tension: FloatArray, slope: FloatArray, middle: float
    ) -> tuple[float, FloatArray]:
        """The objective at tensions t (m,) and its gradient, given dt/dx (m,) (diagonal)."""
        if self.linear:
            return float(np.sum(tension)), slope
        centred = tension - middle if self.centred else tension
        return 0.5 * float(centred @ centred), centred * slope


METHODS: dict[str, TensionMethod] = {
    "lp": TensionMethod("lp", linear=True, centred=False, pott_closed_form=False),
    "min_norm": TensionMethod("min_norm", linear=False, centred=False, pott_closed_form=False),
    "closed_form": TensionMethod("closed_form", linear=False, centred=True, pott_closed_form=True),
}
TENSION_METHODS = tuple(METHODS)


def tension_method(name: str, argument: str = "tension_method") -> TensionMethod:
    """The table entry of ``name``; a ValueError naming ``argument`` for an unknown one."""
    return METHODS[check_choice(argument, name, TENSION_METHODS)]


class MethodKeywords(TypedDict):
    """The three method keywords of the public functions, as a ``**`` argument."""

    cable_model: str
    tension_method: str
    statics: str


@dataclass(frozen=True)
class IKOptions:
    """The choices of an inverse kinematics solve, validated on construction.

    Parameters
    ----------
    cable_model : {"catenary", "straight"}, default "catenary"
        ``catenary``: Irvine's elastic catenary (sag); ``straight``: chords, no sag.
    tension_method : {"lp", "min_norm", "closed_form"}, default "lp"
        What the tension distribution minimises (:data:`METHODS`).
    statics : {"decoupled", "coupled"}, default "decoupled"
        ``decoupled``: the seed's method (straight tensions, then each catenary); ``coupled``:
        exact equilibrium with the sagging cables. Ignored by the straight model.
    """

    cable_model: str = DEFAULT_CABLE_MODEL
    tension_method: str = DEFAULT_TENSION_METHOD
    statics: str = DEFAULT_STATICS

    def __post_init__(self) -> None:
        check_choice("cable_model", self.cable_model, CABLE_MODELS)
        check_choice("tension_method", self.tension_method, TENSION_METHODS)
        check_choice("statics", self.statics, STATICS)

    def keywords(self) -> MethodKeywords:
        """The three choices as keywords: ``inverse_kinematics(robot, P, **options.keywords())``."""
        return MethodKeywords(
            cable_model=self.cable_model, tension_method=self.tension_method, statics=self.statics
        )

    @property
    def method(self) -> TensionMethod:
        """The tension method's table entry."""
        return METHODS[self.tension_method]

    @classmethod
    def of(
        cls,
        options: IKOptions | None = None,
        *,
        cable_model: str | None = None,
        tension_method: str | None = None,
        statics: str | None = None,
    ) -> IKOptions:
        """``options`` (default: :data:`DEFAULT`) with the keywords that are not None replaced:
        how every public function turns its keywords into one validated value."""
        if options is None:
            options = DEFAULT
        elif not isinstance(options, IKOptions):
            raise ValueError(f"`options` must be an IKOptions, got {type(options).__name__}")
        if cable_model is None and tension_method is None and statics is None:
            return options
        return cls(
            cable_model=options.cable_model if cable_model is None else cable_model,
            tension_method=(options.tension_method if tension_method is None else tension_method),
            statics=options.statics if statics is None else statics,
        )


DEFAULT = IKOptions()
