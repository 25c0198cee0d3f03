"""Whether the compiled kernels are used, and where numba caches them: the switch that the
solvers read (they import this module, not the package, whose :func:`cdpr.compiled.warm` calls
them).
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
