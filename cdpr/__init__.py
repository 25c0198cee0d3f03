"""CDPR-Sag numerical core: tension distribution, Irvine catenary, sag-aware inverse kinematics,
workspace sampling, ANFIS surrogates and trajectories. Pure numpy/scipy; no web imports.

The front door::

    from cdpr import Robot, inverse_kinematics, forward_kinematics, presets

    robot = presets.paper()
    ik = inverse_kinematics(robot, [0.5, 0.0, 1.5])  # IKResult
    fk = forward_kinematics(robot, ik.cable_length)  # FKResult: back to the pose

``Robot``, ``Cable`` and ``Platform`` (a rigid 6-DOF platform) are imported with the package;
the solvers, their results and ``presets`` on first use (the solvers pull in scipy, which
``import cdpr`` alone need not).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from cdpr.robot import Cable, Platform, Robot

if TYPE_CHECKING:
    from cdpr import presets
    from cdpr.forward import FKResult, forward_kinematics
    from cdpr.statics import IKResult, inverse_kinematics

__all__ = [
    "Cable",
    "FKResult",
    "IKResult",
    "Platform",
    "Robot",
    "forward_kinematics",
    "inverse_kinematics",
    "presets",
]
__version__ = "0.1.0"

# Where each name imported on first use lives.
_LAZY = {
    "inverse_kinematics": "cdpr.statics",
    "IKResult": "cdpr.statics",
    "forward_kinematics": "cdpr.forward",
    "FKResult": "cdpr.forward",
}


def __getattr__(name: str) -> Any:
    if name == "presets":
        return importlib.import_module("cdpr.presets")
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cdpr' has no attribute {name!r}")
