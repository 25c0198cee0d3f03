"""Micro-batching of small inverse kinematics requests.

Many clients in a control loop send one pose at a time. Solving each alone costs the core's
fixed per-call overhead (about 0.4 ms, almost all of it numpy dispatch) for a few microseconds of
arithmetic. Requests for the same robot revision and methods that reach the event loop together
are solved in one vectorised core call instead, each getting back its own rows: nothing waits on
a timer (the batch is flushed by ``loop.call_soon``, right after the handlers that were ready
have queued their poses), so a lone request is answered as fast as before and a burst costs
about one call.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, Self, TypeVar

import numpy as np

from cdpr.robot import Robot
from cdpr.statics import IKResult
from service.kinematics.schemas import IKRequest
from service.kinematics.service import compute


class _RowResult(Protocol):
    def take(self, indices: Any) -> Self: ...


Item = TypeVar("Item")
Result = TypeVar("Result", bound=_RowResult)


@dataclass
class _Group(Generic[Item, Result]):
    context: Any  # what the group's core call needs besides the items (robot, methods)
    items: list[Item] = field(default_factory=list)
    sizes: list[int] = field(default_factory=list)
    futures: list[asyncio.Future[Result]] = field(default_factory=list)


class MicroBatcher(Generic[Item, Result]):
    """Per event loop: requests with the same key that reach the loop together are solved in
    one core call, ``solve_group(context, items)``, whose result (rows of every item in order,
    a :class:`cdpr.types.Rows`) each gets its own rows of. A group is flushed by
    ``loop.call_soon`` or when it would pass ``max_rows``."""

    def __init__(
        self, solve_group: Callable[[Any, list[Item]], Result], max_rows: int = 4096
    ) -> None:
        self.solve_group = solve_group
        self.max_rows = max_rows
        self._groups: dict[Hashable, _Group[Item, Result]] = {}
        self._scheduled = False
        self.calls = 0  # core calls made (for tests and metrics)

    async def submit(self, key: Hashable, context: Any, item: Item, rows: int) -> Result:
        """The group's result rows of ``item`` (``rows`` of them)."""
        loop = asyncio.get_running_loop()
        group = self._groups.get(key)
        if group is None or sum(group.sizes) + rows > self.max_rows:
            if group is not None:
                self._run(group)
            group = self._groups[key] = _Group(context)
        future: asyncio.Future[Result] = loop.create_future()
        group.items.append(item)
        group.sizes.append(rows)
        group.futures.append(future)
        if not self._scheduled:
            self._scheduled = True
            loop.call_soon(self._flush)
        return await future

    def _flush(self) -> None:
        self._scheduled = False
        groups, self._groups = self._groups, {}
        for group in groups.values():
            self._run(group)

    def _run(self, group: _Group[Item, Result]) -> None:
        self.calls += 1
        try:
            result = self.solve_group(group.context, group.items)
        except Exception as error:  # every request of the group gets the same error
            for future in group.futures:
                if not future.done():
                    future.set_exception(error)
            return
        start = 0
        for rows, future in zip(group.sizes, group.futures, strict=True):
            if not future.done():  # a client that went away
                future.set_result(result.take(np.arange(start, start + rows)))
            start += rows


def _solve_poses(context: tuple[Robot, IKRequest], items: list[np.ndarray]) -> IKResult:
    robot, request = context
    return compute(robot, np.concatenate(items), request)


class IKBatcher(MicroBatcher[np.ndarray, IKResult]):
    """Small IK requests of the same robot revision and methods, one core call per group."""

    def __init__(self, max_poses: int = 4096) -> None:
        super().__init__(_solve_poses, max_poses)

    async def solve(self, robot: Robot, revision: Hashable, request: IKRequest) -> IKResult:
        """The core result for this request's poses, computed together with its neighbours."""
        poses = np.asarray(request.poses, dtype=np.float64).reshape(-1, 3)
        key = (revision, request.cable_model, request.tension_method, request.statics)
        return await self.submit(key, (robot, request), poses, len(poses))
