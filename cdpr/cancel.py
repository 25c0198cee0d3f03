"""Cooperative cancellation of long computations.

A caller that must bound a computation (a request's deadline, a client that went away, a
process asked to stop) runs it inside :func:`cancellable` with a callable that says when to
stop. The core's long loops (the blocks of :func:`cdpr.statics.inverse_kinematics`, the
linearisation steps of the coupled statics, the per-pose solvers and every SLSQP evaluation)
call :func:`checkpoint`, which raises :class:`Cancelled` once the callable returns a reason.
The callable lives in a context variable, so it follows the computation into the functions it
calls (and into a thread started with ``contextvars.copy_context().run``) without every
signature carrying it; outside :func:`cancellable` a checkpoint costs one lookup.

A solver call that cannot checkpoint (one HiGHS run) bounds itself instead: the callable may
carry the caller's deadline (a ``deadline`` attribute, in ``time.monotonic()`` seconds), and
:func:`time_left` tells such a call how long it may run (HiGHS's ``time_limit``); outside any
deadline it is :data:`SOLVER_CALL_SECONDS`, so that no single call runs unbounded.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from time import monotonic
from typing import Any, TypeVar

T = TypeVar("T")

StopReason = Callable[[], str | None]

_should_stop: ContextVar[StopReason | None] = ContextVar("cdpr_should_stop", default=None)


class Cancelled(Exception):
    """The computation was stopped by its caller; ``reason`` says why (e.g. ``deadline``)."""

    def __init__(self, reason: str) -> None:
        super().__init__(f"computation stopped: {reason}")
        self.reason = reason


@contextmanager
def cancellable(should_stop: StopReason | None) -> Iterator[None]:
    """Run the body with ``should_stop`` checked at every :func:`checkpoint`: it returns None
    to go on, or the reason to stop (raised as :class:`Cancelled`)."""
    token = _should_stop.set(should_stop)
    try:
        yield
    finally:
        _should_stop.reset(token)


def call_cancellable(
    should_stop: StopReason | None, work: Callable[..., T], *args: Any, **kwargs: Any
) -> T:
    """``work(*args, **kwargs)`` inside :func:`cancellable`: how a caller that holds a
    ``should_stop`` (a request's compute pool) runs any core function under it."""
    with cancellable(should_stop):
        return work(*args, **kwargs)


# The longest one solver call without checkpoints (a HiGHS LP or QP of one pose, ms when it
# goes well) may run when no deadline is nearer: past it the call gives up (its pose is solved
# another way, or reported unsolved) rather than hold its thread.
SOLVER_CALL_SECONDS = 10.0


def time_left() -> float:
    """Seconds one solver call without checkpoints may run: the time to the running
    computation's deadline (the ``deadline`` attribute of its ``should_stop``, if any), at most
    :data:`SOLVER_CALL_SECONDS`; raises :class:`Cancelled` once the caller asks to stop."""
    checkpoint()
    should_stop = _should_stop.get()
    deadline = getattr(should_stop, "deadline", None)
    if deadline is None:
        return SOLVER_CALL_SECONDS
    left = float(deadline) - monotonic()
    if left <= 0:
        raise Cancelled("deadline")
    return min(SOLVER_CALL_SECONDS, left)


def checkpoint() -> None:
    """Raise :class:`Cancelled` if the caller of the running computation asked it to stop."""
    should_stop = _should_stop.get()
    if should_stop is not None:
        reason = should_stop()
        if reason is not None:
            raise Cancelled(reason)
