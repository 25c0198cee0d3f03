"""BLAS threads of the ANFIS kernels: one, chosen here rather than left to the environment.

The matrices of a fit and of a prediction are small (rules x (inputs + 1) by a block of rows, or
rules² normal equations): a BLAS that splits them over every core gains little when the machine
is idle, and when another process is busy on the other core each product waits for the slower
thread (the seed paper's fit took 26.5 s beside a busy process with OpenBLAS's default threads,
5.5 s single-threaded on the same machine). So :func:`single_blas_thread` limits BLAS to one
thread, with threadpoolctl, for the duration of a fit or of a large prediction.

A :class:`threadpoolctl.ThreadpoolController` is built once (finding the loaded libraries costs
milliseconds); entering the limit afterwards costs a few tens of microseconds, so one-pose
predictions do not enter it (``cdpr.anfis.predictor.SMALL``).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from threadpoolctl import ThreadpoolController

_lock = threading.Lock()
_controller: ThreadpoolController | None = None
_local = threading.local()


def _get_controller() -> ThreadpoolController:
    global _controller
    with _lock:
        if _controller is None:
            _controller = ThreadpoolController()
        return _controller


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread (re-entrant: an inner use costs nothing)."""
    if getattr(_local, "depth", 0) > 0:
        _local.depth += 1
        try:
            yield
        finally:
            _local.depth -= 1
        return
    _local.depth = 1
    try:
        with _get_controller().limit(limits=1, user_api="blas"):
            yield
    finally:
        _local.depth = 0
