"""Micro-batching of small kinematics requests: one batcher type for ``ik`` and ``fk``.

Many clients in a control loop send one pose (or one set of cable lengths) at a time. Solving
each alone pays the core's fixed per-call overhead (mostly numpy dispatch) for a few
microseconds of arithmetic. Requests for the same robot revision and methods that reach the
event loop together are solved in one vectorised core call instead, each getting back its own
rows: nothing waits on a timer (the batch is flushed by ``loop.call_soon``, right after the
handlers that were ready have queued their rows), so a lone request is answered as fast as
alone and a burst costs about one call. docs/benchmarks.md has the measured figures.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Generic, Protocol, Self, TypeVar

import numpy as np

from cdpr.robot import Robot


class _RowResult(Protocol):
    def take(self, indices: np.ndarray) -> Self: ...


Body = TypeVar("Body")
Item = TypeVar("Item")
Result = TypeVar("Result", bound=_RowResult)


@dataclass
class _Group(Generic[Body, Item, Result]):
    robot: Robot
    body: Body  # the first request's: its methods are the group's (they are in the key)
    items: list[Item] = field(default_factory=list)
    sizes: list[int] = field(default_factory=list)
    futures: list[asyncio.Future[Result]] = field(default_factory=list)


class Batcher(Generic[Body, Item, Result]):
    """Per event loop: requests of the same key that reach the loop together are solved in one
    core call, each getting its own rows of the result (a :class:`cdpr.types.Rows`).

    ``split(body)`` gives a request's methods (the key, with the robot revision), its item (what
    the core call concatenates) and its row count; ``solve_group(robot, body, items)`` solves
    the items of a group in one core call, with the methods of ``body``. A group is flushed by
    ``loop.call_soon`` or when it would pass ``max_rows``.
    """

    def __init__(
        self,
        split: Callable[[Body], tuple[Hashable, Item, int]],
        solve_group: Callable[[Robot, Body, list[Item]], Result],
        max_rows: int = 4096,
    ) -> None:
        self.split = split
        self.solve_group = solve_group
        self.max_rows = max_rows
        self._groups: dict[Hashable, _Group[Body, Item, Result]] = {}
        self._scheduled = False
        self.calls = 0  # core calls made (for tests and metrics)

    async def solve(self, robot: Robot, revision: Hashable, body: Body) -> Result:
        """The core result of ``body``'s rows, computed together with its neighbours'."""
        methods, item, rows = self.split(body)
        key = (revision, methods)
        loop = asyncio.get_running_loop()
        group = self._groups.get(key)
        if group is None or sum(group.sizes) + rows > self.max_rows:
            if group is not None:
                self._run(group)
            group = self._groups[key] = _Group(robot, body)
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

    def _run(self, group: _Group[Body, Item, Result]) -> None:
        self.calls += 1
        try:
            result = self.solve_group(group.robot, group.body, group.items)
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
