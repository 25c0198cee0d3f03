"""The app's long-lived objects (settings, database, caches, batchers, queue, compute pool): one
:class:`AppState`, filled once by ``create_app``, each object read through its typed key.

The layer that owns an object declares its key beside the dependency that reads it
(``service.db.deps.DATABASE``, ``service.robots.deps.ROBOT_CACHE``, …), so a lower layer reads
its object without importing the app, and mypy checks the type where the object is put and
where it is read.
"""

from __future__ import annotations

from typing import Any, Generic, TypeVar, cast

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
        return state_of(app).get(self)


class AppState:
    """The app's objects by key; each key is put once."""

    __slots__ = ("_objects",)

    def __init__(self) -> None:
        self._objects: dict[StateKey[Any], Any] = {}

    def put(self, key: StateKey[T], value: T) -> None:
        if key in self._objects:
            raise RuntimeError(f"the app's {key.name} is set already")
        self._objects[key] = value

    def get(self, key: StateKey[T]) -> T:
        try:
            return cast(T, self._objects[key])
        except KeyError:
            raise LookupError(f"the app has no {key.name} (create_app puts it)") from None


def install(app: Starlette, state: AppState) -> None:
    """Make ``state`` the app's (``app.state`` holds nothing else)."""
    app.state.objects = state


def state_of(app: Starlette) -> AppState:
    state: AppState = app.state.objects
    return state
