"""Forward kinematics with sagging cables: where the end effector settles for given lengths.

:func:`forward_kinematics` is the entry point and :class:`FKResult` its result. The package is
split by job:

- :mod:`~cdpr.forward.solve` — the entry point, the three cable models and the result's assembly;
- :mod:`~cdpr.forward.result` — :class:`FKResult` and the normalisation of the lengths;
- :mod:`~cdpr.forward.straight` — the straight-cable least-squares pose (trilateration, then
  Gauss-Newton): the start of the sagging solve;
- :mod:`~cdpr.forward.start` — the equilibrium linearised about that pose (the first Newton
  iterate);
- :mod:`~cdpr.forward.newton` — Newton on the 3 + 2m equations of sagging cables;
- :mod:`~cdpr.forward.globalised` — what Newton from its start cannot settle: the reach of the
  inextensible cables and a descent of the effector's potential energy;
- :mod:`~cdpr.forward.chords`, :mod:`~cdpr.forward.rows` — the straight geometry of a batch and
  reductions over its short cable axis.

The 3 x 3 solves are :mod:`cdpr.linalg`'s, the statuses :mod:`cdpr.status`'s.
"""

from cdpr.forward.result import FK_COLUMNS, FK_FIELDS, FKResult, as_cable_lengths
from cdpr.forward.solve import FORCE_TOLERANCE, forward_kinematics
from cdpr.status import FK_STATUSES

__all__ = [
    "FK_COLUMNS",
    "FK_FIELDS",
    "FK_STATUSES",
    "FORCE_TOLERANCE",
    "FKResult",
    "as_cable_lengths",
    "forward_kinematics",
]
