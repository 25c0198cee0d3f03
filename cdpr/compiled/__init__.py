"""Compiled (numba) kernels of the core's hot loops; the numpy code stays the reference.

Each kernel computes, pose by pose, the same arithmetic as the vectorised numpy code it stands
for (the same formulas, branches and iteration rules), so that the two agree to rounding; the
tests (tests/cdpr/test_compiled*.py) hold them equal. The kernels are compiled lazily on first
use with ``cache=True``: the machine code is written to numba's cache and later processes load
it instead of compiling (:func:`warm` compiles or loads every kernel at once, for a process to
call before it serves).

``CDPR_COMPILED=0`` (or ``false``/``no``/``off``) in the environment forces the numpy reference
everywhere; :func:`use_compiled` switches it at run time (tests, debugging). Without numba the
numpy path is used too.

The cache lives beside the modules (``__pycache__``) when that directory is writable; otherwise
``NUMBA_CACHE_DIR`` when set, else a directory under the system's temporary directory.
"""

from __future__ import annotations

import time

from cdpr.compiled.switch import AVAILABLE, enabled, set_enabled, use_compiled

__all__ = ["AVAILABLE", "enabled", "set_enabled", "use_compiled", "warm"]


def warm() -> float:
    """Compile (or load from the cache) every kernel; returns the seconds it took."""
    start = time.perf_counter()
    if AVAILABLE:
        import numpy as np

        from cdpr import presets
        from cdpr.compiled import anfis, ik
        from cdpr.forward import forward_kinematics

        ik.warm()
        # The FK kernels are warmed through the solver, with the argument types it passes.
        forward_kinematics(presets.paper(), np.full(4, 5.5))
        anfis.warm()
    return time.perf_counter() - start
