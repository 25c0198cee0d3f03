"""BLAS threads of the ANFIS kernels: one, chosen here rather than left to the environment.

The matrices of a fit and of a prediction are small (rules x (inputs + 1) by a block of rows, or
rules² normal equations): a BLAS that splits them over every core gains little when the machine
is idle, and when another process is busy on the other core each product waits for the slower
thread (docs/benchmarks.md, "ANFIS training", has the fit idle and loaded with and without the
limit). So :func:`single_blas_thread` limits BLAS to one
thread, with threadpoolctl, for the duration of a fit or of a large prediction.

A :class:`threadpoolctl.ThreadpoolController` is built once (finding the loaded libraries costs
milliseconds); entering the limit afterwards costs a few tens of microseconds, so predictions
of at most ``cdpr.anfis.predictor.BLOCK`` poses do not enter it.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from typing import Any

from threadpoolctl import ThreadpoolController

_lock = threading.Lock()
_controller: ThreadpoolController | None = None
# The BLAS thread count is one setting of the process, not of a thread: the first user applies
# the limit and the last one to leave restores it, whichever threads they run in (a worker may
# fit while the API's threads predict).
_users = 0
_limiter: Any = None


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread (re-entrant, and shared by concurrent threads: the
    limit holds until the last of them leaves)."""
    global _controller, _users, _limiter
    with _lock:
        if _users == 0:
            if _controller is None:
                _controller = ThreadpoolController()
            _limiter = _controller.limit(limits=1, user_api="blas")
        _users += 1
    try:
        yield
    finally:
        with _lock:
            _users -= 1
            if _users == 0:
                _limiter.restore_original_limits()
                _limiter = None
