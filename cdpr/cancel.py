"""Cooperative cancellation of long computations.

A caller that must bound a computation (a request's deadline, a client that went away, a
process asked to stop) runs it inside :func:`cancellable` with a callable that says when to
stop. The core's long loops (the blocks of :func:`cdpr.statics.inverse_kinematics`, the
linearisation steps of the coupled statics, the per-pose solvers and every SLSQP evaluation)
call :func:`checkpoint`, which raises :class:`Cancelled` once the callable returns a reason.
The callable lives in a context variable, so it follows the computation into the functions it
calls (and into a thread started with ``contextvars.copy_context().run``) without every
signature carrying it; outside :func:`cancellable` a checkpoint costs one lookup.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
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


def checkpoint() -> None:
    """Raise :class:`Cancelled` if the caller of the running computation asked it to stop."""
    should_stop = _should_stop.get()
    if should_stop is not None:
        reason = should_stop()
        if reason is not None:
            raise Cancelled(reason)
