"""Bounded compute: what a request may cost, where it runs, and when it stops.

Every solve of a request goes through :class:`ComputePool` (one per app, :func:`compute_of`):

- its cost, in estimated seconds, is the caller's: a number it hands to :meth:`ComputePool.run`
  and :meth:`ComputePool.is_inline` (the core estimates its solvers: ``cdpr.costs``);
- work estimated under ``CDPR_INLINE_COMPUTE_SECONDS`` may run on the event loop (the caller's
  choice: a thread hop costs more than it);
- other work runs in a bounded pool of ``CDPR_COMPUTE_THREADS`` threads, admitted while the
  estimated seconds of the admitted work (queued or running) stay within
  ``CDPR_COMPUTE_BUDGET_SECONDS``; beyond, 503 problem+json with ``Retry-After`` (an idle pool
  admits one request whatever its estimate: the deadline bounds it);
- it stops (cooperatively: ``work`` gets a ``should_stop`` callable to hand to the core, e.g.
  ``inverse_kinematics(..., should_stop=should_stop)`` or ``cdpr.cancel.call_cancellable``) when
  the request's deadline
  ``CDPR_REQUEST_DEADLINE_SECONDS`` passes (504 problem+json; 0: no deadline), when the client
  disconnects, or when the process shuts down (:func:`cancel_all`, called on SIGTERM), so that
  an abandoned request frees its thread and its budget within about a checkpoint's time;
- a computation that does not stop within :data:`STUCK_GRACE_SECONDS` of its deadline (a
  solver call without checkpoints that does not return) is answered 504 all the same and its
  budget freed; its thread is *stuck*, counted apart (:meth:`ComputePool.jammed`, which
  ``/readyz`` reports) until it returns, and while as many threads are stuck as the pool has,
  new work is refused (503) rather than piled on them.

The ``should_stop`` handed to ``work`` carries the deadline (its ``deadline`` attribute, in
``time.monotonic()`` seconds), which the core's solver calls without checkpoints read to bound
themselves (``cdpr.cancel.time_left``: HiGHS's ``time_limit``).

Use it from a route (as `ik`, `fk` and the workspace do)::

    pool = compute_of(request)
    cost = cdpr.costs.estimate_ik_seconds(n_poses, robot.n_cables, cable_model, statics)
    if pool.is_inline(cost):
        result = solve(lambda: None)
    else:
        result = await pool.run(solve, cost=cost, request=request)  # solve(should_stop)

(service.kit imports no core: the core's exception for a stop is recognised by the token's
reason being set when ``work`` raises.)
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
import weakref
from collections.abc import Callable
from typing import TypeVar

import anyio
import anyio.to_thread
from starlette.requests import Request

from service.kit.errors import DeadlineExceeded, Unavailable
from service.kit.settings import Settings
from service.kit.state import StateKey

T = TypeVar("T")
ShouldStop = Callable[[], str | None]  # None: go on; else the reason to stop

# How long past its deadline a computation may take to stop before its request is answered
# and its thread counted as stuck (a checkpoint is milliseconds away in the core).
STUCK_GRACE_SECONDS = 0.5


class _Token:
    """The ``should_stop`` of one computation (callable), with its deadline and its state."""

    def __init__(self, deadline: float | None, cost: float) -> None:
        self.deadline = deadline
        self.cost = cost
        self.reason: str | None = None
        self.started: float | None = None  # monotonic time its thread took it up
        self.finished = False
        self._scope: anyio.CancelScope | None = None  # the wait for its outcome
        self._loop: asyncio.AbstractEventLoop | None = None

    def stop(self, reason: str) -> None:
        """Ask the computation to stop (at its next checkpoint); if its thread has not come
        back :data:`STUCK_GRACE_SECONDS` later, its request is answered without it (any
        thread may call this)."""
        self.reason = reason
        scope, loop = self._scope, self._loop
        if scope is not None and loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(_shorten, scope, STUCK_GRACE_SECONDS)

    def __call__(self) -> str | None:
        return self.should_stop()

    def should_stop(self) -> str | None:
        if self.reason is None and self.deadline is not None and time.monotonic() > self.deadline:
            self.reason = "deadline"
        return self.reason


_pools: weakref.WeakSet[ComputePool] = weakref.WeakSet()


def stuck_threads() -> int:
    """Threads of this process stuck in a computation whose request was answered."""
    return sum(pool.stuck for pool in list(_pools))


def cancel_all(reason: str = "shutdown") -> int:
    """Stop every running computation of this process (on SIGTERM); how many were running."""
    return sum(pool.cancel_running(reason) for pool in list(_pools))


class ComputePool:
    def __init__(
        self, *, threads: int, budget_seconds: float, deadline_seconds: float, inline_seconds: float
    ) -> None:
        self.threads = threads
        self.budget_seconds = budget_seconds
        self.deadline_seconds = deadline_seconds
        self.inline_seconds = inline_seconds
        self.admitted_seconds = 0.0  # estimated cost of the admitted work, queued or running
        self.admitted = 0
        self._lock = threading.Lock()
        self._tokens: set[_Token] = set()
        self._stuck: set[_Token] = set()  # answered, their threads still running
        self._limiter: anyio.CapacityLimiter | None = None
        _pools.add(self)

    @classmethod
    def from_settings(cls, settings: Settings) -> ComputePool:
        return cls(
            threads=settings.compute_threads,
            budget_seconds=settings.compute_budget_seconds,
            deadline_seconds=settings.request_deadline_seconds,
            inline_seconds=settings.inline_compute_seconds,
        )

    def is_inline(self, cost: float) -> bool:
        """Small enough for the event loop."""
        return cost <= self.inline_seconds

    def cancel_running(self, reason: str) -> int:
        with self._lock:
            tokens = list(self._tokens | self._stuck)
        for token in tokens:
            token.stop(reason)
        return len(tokens)

    @property
    def stuck(self) -> int:
        """Threads still running a computation whose request was answered (past its deadline)."""
        with self._lock:
            return len(self._stuck)

    def jammed(self) -> str | None:
        """None, or why the pool is jammed: threads stuck past their deadline (``/readyz``)."""
        with self._lock:
            stuck = list(self._stuck)
        if not stuck:
            return None
        now = time.monotonic()
        oldest = max(now - (token.deadline or now) for token in stuck)
        return (
            f"jammed: {len(stuck)} of {self.threads} compute threads stuck in a computation "
            f"past its deadline (the oldest by {oldest:.0f} s)"
        )

    def _admit(self, cost: float) -> None:
        with self._lock:
            if len(self._stuck) >= self.threads:
                raise Unavailable(
                    f"the compute pool is jammed: {len(self._stuck)} threads are stuck in "
                    "computations past their deadline; try again later",
                    headers={"Retry-After": "30"},
                )
            if self.admitted and self.admitted_seconds + cost > self.budget_seconds:
                wait = max(1, min(60, math.ceil(self.admitted_seconds / self.threads)))
                raise Unavailable(
                    f"the compute pool is full: {self.admitted} requests of about "
                    f"{self.admitted_seconds:.1f} s of estimated work are admitted, this one "
                    f"needs about {cost:.1f} s (CDPR_COMPUTE_BUDGET_SECONDS = "
                    f"{self.budget_seconds:g}); try again later or submit a job",
                    headers={"Retry-After": str(wait)},
                )
            self.admitted_seconds += cost
            self.admitted += 1

    def _release(self, cost: float) -> None:
        with self._lock:
            self.admitted -= 1
            self.admitted_seconds = 0.0 if self.admitted == 0 else self.admitted_seconds - cost

    async def run(
        self, work: Callable[[ShouldStop], T], *, cost: float, request: Request | None = None
    ) -> T:
        """``work(should_stop)`` in the pool, admitted by ``cost`` (estimated seconds), stopped
        at the deadline (504), when ``request``'s client disconnects, or on shutdown (503):
        ``work`` passes ``should_stop`` to the core, which raises once it returns a reason."""
        self._admit(cost)
        deadline = time.monotonic() + self.deadline_seconds if self.deadline_seconds > 0 else None
        token = _Token(deadline, cost)
        if self._limiter is None:
            self._limiter = anyio.CapacityLimiter(self.threads)

        def call() -> tuple[bool, T | BaseException]:
            # The outcome is returned, never raised, so that it crosses the task group as is.
            token.started = time.monotonic()
            try:
                return True, work(token)
            except BaseException as error:
                return False, error
            finally:
                with self._lock:
                    token.finished = True
                    self._stuck.discard(token)

        outcome: tuple[bool, T | BaseException] | None = None
        with self._lock:
            self._tokens.add(token)
        try:
            async with anyio.create_task_group() as group:
                if request is not None:
                    group.start_soon(_watch_disconnect, request, token)
                wait = (
                    None
                    if deadline is None
                    else max(0.0, deadline - time.monotonic()) + STUCK_GRACE_SECONDS
                )
                # A running computation checks the deadline itself and stops at its next
                # checkpoint; one that has not stopped STUCK_GRACE_SECONDS after it (or after
                # token.stop) is abandoned (answered, its thread counted as stuck until it
                # returns). The timeout also bounds the wait for a free thread.
                with anyio.move_on_after(wait) as scope:
                    token._scope, token._loop = scope, asyncio.get_running_loop()
                    if token.reason is not None:  # stopped before it started
                        _shorten(scope, STUCK_GRACE_SECONDS)
                    outcome = await anyio.to_thread.run_sync(
                        call, limiter=self._limiter, abandon_on_cancel=True
                    )
                token._scope = None
                group.cancel_scope.cancel()
        finally:
            with self._lock:
                self._tokens.discard(token)
                if outcome is None and token.started is not None and not token.finished:
                    self._stuck.add(token)
                    token.reason = token.reason or "deadline"
            self._release(cost)
        if outcome is None:  # stopped or past the deadline: waiting for a thread, or stuck
            token.reason = token.reason or "deadline"
        else:
            ok, value = outcome
            if ok:
                return value  # type: ignore[return-value]
            if token.reason is None:  # an error of the work itself (a 422, a bug)
                assert isinstance(value, BaseException)
                raise value
        if token.reason == "deadline":
            raise DeadlineExceeded(
                f"the computation was stopped after the request deadline of "
                f"{self.deadline_seconds:g} s (CDPR_REQUEST_DEADLINE_SECONDS); send fewer "
                "poses per request, or submit a job"
            )
        raise Unavailable(
            f"the computation was stopped ({token.reason})", headers={"Retry-After": "5"}
        )


async def _watch_disconnect(request: Request, token: _Token) -> None:
    """Mark the token once the client has gone (the body is read already: the next ASGI
    message is the disconnect)."""
    while True:
        message = await request.receive()
        if message["type"] == "http.disconnect":
            token.stop("client disconnected")
            return


def _shorten(scope: anyio.CancelScope, seconds: float) -> None:
    """End ``scope`` within ``seconds`` (in the event loop's thread)."""
    scope.deadline = min(scope.deadline, anyio.current_time() + seconds)


COMPUTE: StateKey[ComputePool] = StateKey("compute pool")


def compute_of(request: Request) -> ComputePool:
    """The app's pool."""
    return COMPUTE.of(request.app)
