"""The app's long-lived objects (settings, database, caches, batchers, queue, compute pool): one
:class:`AppState`, filled once by ``create_app``, each object read through its typed key.

The layer that owns an object declares its key beside the dependency that reads it
(``service.db.deps.DATABASE``, ``service.robots.deps.ROBOT_CACHE``, …), so a lower layer reads
its object without importing the app, and mypy checks the type where the object is put and
where it is read.
"""

from __future__ import annotations

from typing import Any, Generic, TypeVar

from starlette.applications import Starlette

T = TypeVar("T")


class StateKey(Generic[T]):
    """The typed name of one of the app's objects."""

    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return f"StateKey({self.name!r})"

    def of(self, app: Starlette) -> T:
        """This key's object in ``app`` (``request.app``)."""
        objects: dict[StateKey[Any], Any] = app.state.objects.objects
        try:
            return objects[self]
        except KeyError:
            raise LookupError(f"the app has no {self.name} (create_app puts it)") from None


class AppState:
    """The app's objects by key; each key is put once."""

    __slots__ = ("objects",)

    def __init__(self) -> None:
        self.objects: dict[StateKey[Any], Any] = {}

    def put(self, key: StateKey[T], value: T) -> None:
        if key in self.objects:
            raise RuntimeError(f"the app's {key.name} is set already")
        self.objects[key] = value


def install(app: Starlette, state: AppState) -> None:
    """Make ``state`` the app's (``app.state`` holds nothing else)."""
    app.state.objects = state
