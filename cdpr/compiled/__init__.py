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

import importlib.util
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_OFF = {"0", "false", "no", "off"}


def _configure_cache() -> None:
    """Point numba's cache at a writable directory before numba is imported."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = Path(__file__).resolve().parent
    target = here / "__pycache__"
    try:
        target.mkdir(exist_ok=True)
        writable = os.access(target, os.W_OK | os.X_OK)
    except OSError:
        writable = False
    if not writable:
        os.environ["NUMBA_CACHE_DIR"] = str(Path(tempfile.gettempdir()) / "cdpr-numba-cache")


_configure_cache()

# numba itself is imported with the first kernel module, not here (it is slow to import).
AVAILABLE = importlib.util.find_spec("numba") is not None

_enabled = AVAILABLE and os.environ.get("CDPR_COMPILED", "1").strip().lower() not in _OFF


def enabled() -> bool:
    """Whether the compiled kernels are used (numba importable and not switched off)."""
    return _enabled


def set_enabled(value: bool) -> None:
    """Switch the compiled path on or off for this process (off: the numpy reference)."""
    global _enabled
    _enabled = bool(value) and AVAILABLE


@contextmanager
def use_compiled(value: bool) -> Iterator[None]:
    """Run a block with the compiled path on (True) or off (False), then restore it."""
    before = _enabled
    set_enabled(value)
    try:
        yield
    finally:
        set_enabled(before)


def warm() -> float:
    """Compile (or load from the cache) every kernel; returns the seconds it took."""
    import time

    start = time.perf_counter()
    if AVAILABLE:
        from cdpr.compiled import anfis, forward, ik

        ik.warm()
        forward.warm()
        anfis.warm()
    return time.perf_counter() - start
