"""The statuses of a pose (or a set of cable lengths), shared by every solver of the core.

An unsolvable pose is a status, never an exception. Inverse kinematics and the bounded solvers
report ``ok``, ``infeasible``, ``invalid`` or ``not_converged`` (:data:`IK_STATUSES`); forward
kinematics reports ``ok``, ``not_converged``, ``invalid`` or ``unreachable``
(:data:`FK_STATUSES`). Status arrays are numpy strings of :data:`STATUS_DTYPE`.
"""

from __future__ import annotations

STATUS_OK = "ok"
STATUS_INFEASIBLE = "infeasible"
STATUS_INVALID = "invalid"
STATUS_NOT_CONVERGED = "not_converged"
STATUS_UNREACHABLE = "unreachable"
# Wide enough for the longest status, ``not_converged``.
STATUS_DTYPE = "<U13"

IK_STATUSES = (STATUS_OK, STATUS_INFEASIBLE, STATUS_INVALID, STATUS_NOT_CONVERGED)
FK_STATUSES = (STATUS_OK, STATUS_NOT_CONVERGED, STATUS_INVALID, STATUS_UNREACHABLE)
