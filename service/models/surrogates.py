"""Registered models as sag surrogates of IK and trajectory requests.

A reference is ``"<name>@<alias>"``, ``"<name>/<version>"`` or a bare ``"<name>"`` (its highest
version that is not archived), resolved in the caller's team. Resolution is one small query per
request, so an alias moved by another process is seen on the next request; the rebuilt ANFIS
is cached by (team, name, version), since a version's parameters never change. The cache is the
app's (:class:`Surrogates`, reached by the routes through ``models.deps.SurrogateDep``); a job
that loads its one surrogate passes none.
"""

from __future__ import annotations

import re
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from cdpr.anfis import ANFIS
from cdpr.robot import Robot
from service.db.engine import Database
from service.kit.errors import InvalidInput, NotFound, ServiceError, problem_entry
from service.kit.security import Principal
from service.models import limits, repository
from service.robots.defaults import IKMethods

_REFERENCE = re.compile(r"^(?P<name>[^@/]+)(?:@(?P<alias>[^@/]+)|/(?P<version>[1-9][0-9]*))?$")


@dataclass(frozen=True)
class Surrogate:
    """One version of a registered model, ready to predict the sag of every cable."""

    reference: str
    name: str
    version: int
    version_id: str
    model: ANFIS
    physics: dict[str, Any] | None = None  # of its dataset (VersionPhysics), None: unknown

    def predict(self, X: ArrayLike) -> NDArray[np.float64]:
        """Sag per cable, (n, m) m, for positions X (n, 3) m (a platform model's inputs: its
        pose columns), predicted in blocks of bounded memory
        (:func:`service.models.limits.predict`)."""
        return limits.predict(self.model, X)

    def in_domain(self, X: ArrayLike) -> NDArray[np.bool_]:
        """(n,) True where a position lies inside the box of the model's training inputs."""
        return self.model.in_domain(X)

    @property
    def input_columns_(self) -> tuple[int, ...] | None:
        """The pose columns the model reads (``cdpr.surrogate.model_inputs``); None: x, y, z."""
        return self.model.input_columns_


class SurrogateCache:
    """(team, name, version) -> rebuilt model; bounded, least recently used out first."""

    def __init__(self, max_entries: int = 64) -> None:
        self.max_entries = max_entries
        self._entries: OrderedDict[tuple[str, str, int], tuple[str, ANFIS]] = OrderedDict()
        self._lock = threading.Lock()
        self.loads = 0  # models rebuilt from the database (for tests)

    def get(self, key: tuple[str, str, int], version_id: str) -> ANFIS | None:
        with self._lock:
            entry = self._entries.get(key)
            if entry is None or entry[0] != version_id:
                return None
            self._entries.move_to_end(key)
            return entry[1]

    def put(self, key: tuple[str, str, int], version_id: str, model: ANFIS) -> None:
        with self._lock:
            self.loads += 1
            self._entries[key] = (version_id, model)
            self._entries.move_to_end(key)
            while len(self._entries) > self.max_entries:
                self._entries.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()


def _problem(kind: type[ServiceError], message: str, error_type: str) -> ServiceError:
    return kind.at(("body", "surrogate"), message, error_type=error_type)


def shape_problem(model: ANFIS, robot: Robot) -> str | None:
    """Why ``model`` cannot predict ``robot``'s sag, or None: one output per cable, and inputs
    x, y, z (a platform robot's model may add the angles its data varied)."""
    columns = model.input_columns_
    inputs = "x, y, z" if columns is None else f"pose columns {list(columns)}"
    takes = (
        model.n_features_in_ == 3
        if columns is None
        else robot.platform is not None and len(columns) == model.n_features_in_
    )
    if takes and model.n_outputs_ == robot.n_cables:
        return None
    needs = "x, y, z (and, for a platform robot, angles)"
    return (
        f"has {model.n_features_in_} inputs ({inputs}) and {model.n_outputs_} outputs; robot "
        f"{robot.name!r} needs {needs} and {robot.n_cables} outputs (one per cable)"
    )


def load(
    session: Session,
    principal: Principal,
    reference: str,
    robot: Robot,
    *,
    cache: SurrogateCache | None = None,
) -> Surrogate:
    """The model ``reference`` names, checked against ``robot`` (its name and cables).

    NotFound (naming ``surrogate``) for an unknown model, version or alias, or another team's;
    InvalidInput for a model of another robot name or cable count.
    """
    match = _REFERENCE.match(reference)
    if match is None:
        raise _problem(
            InvalidInput,
            f"`surrogate` must be `name@alias`, `name/version` or `name`, got {reference!r}",
            "value_error",
        )
    name, alias = match["name"], match["alias"]
    team_id = principal.team_id
    if alias is not None:
        found = repository.resolve_alias(session, team_id=team_id, name=name, alias_name=alias)
    else:
        number = int(match["version"]) if match["version"] else None
        found = repository.resolve_number(session, team_id=team_id, name=name, number=number)
    if found is None:
        raise _problem(
            NotFound,
            f"`surrogate` names an unknown model, version or alias: {reference!r}",
            "unknown_model",
        )
    robot_name, version_id, version, physics = found
    if robot_name != robot.name:
        raise _problem(
            InvalidInput,
            f"`surrogate` {reference!r} is a model of robot {robot_name!r}, not {robot.name!r}",
            "wrong_robot",
        )
    key = (team_id, name, version)
    model = cache.get(key, version_id) if cache is not None else None
    if model is None:
        document = repository.parameters(session, version_id)
        if document is None:  # deleted since the query above
            raise _problem(
                NotFound, f"`surrogate` names an unknown model: {reference!r}", "unknown_model"
            )
        try:
            model = limits.rebuild(document)
        except limits.UnusableModel as error:
            raise _problem(
                InvalidInput, f"`surrogate` {reference!r} cannot be used: {error}", "unusable_model"
            ) from None
        if cache is not None:
            cache.put(key, version_id, model)
    problem = shape_problem(model, robot)
    if problem is not None:
        raise _problem(InvalidInput, f"`surrogate` {reference!r} {problem}", "wrong_shape")
    return Surrogate(
        reference=reference,
        name=name,
        version=version,
        version_id=version_id,
        model=model,
        physics=physics,
    )


PHYSICS_FIELDS = ("cable_model", "tension_method", "statics")
Request = TypeVar("Request", bound=IKMethods)


def with_surrogate_physics(
    request: Request, surrogate: Surrogate, *, allow_mismatch: bool = False
) -> Request:
    """``request`` with the methods ``surrogate`` was trained with where it leaves them out.

    A surrogate predicts the sag of the physics of its dataset: compared with another tension
    method its "error" is the difference of two methods (a model of `min_norm` sag errs by
    16.5 mm at most along the closed curve against the default `lp`, by 0.88 mm against
    `min_norm`: docs/physics.md). So a method the request sets
    (``model_fields_set``) to another value than the surrogate's is a 422 naming the field and
    both values, unless ``allow_mismatch`` (the request's ``allow_physics_mismatch``). Methods
    the version does not know (uploaded data, an import without a dataset) are left as they
    are.
    """
    known = surrogate.physics or {}
    given = request.model_fields_set
    updates: dict[str, str] = {}
    errors = []
    for field in PHYSICS_FIELDS:
        trained = known.get(field)
        asked = getattr(request, field)
        if trained is None or asked == trained:
            continue
        if field not in given:
            updates[field] = trained
        elif not allow_mismatch:
            message = (
                f"`{field}` is {asked!r}, but surrogate {surrogate.reference!r} (version "
                f"{surrogate.version} of {surrogate.name!r}) was trained on {trained!r} "
                f"data: leave `{field}` out to use {trained!r}, or set "
                f"`allow_physics_mismatch` to true to compare the two anyway"
            )
            errors.append(problem_entry(("body", field), message, error_type="physics_mismatch"))
    if errors:
        raise InvalidInput(" ".join(error["message"] for error in errors), errors=errors)
    return request.model_copy(update=updates) if updates else request


class Surrogates:
    """The surrogates of one app: its database and its cache of rebuilt models."""

    def __init__(self, db: Database, cache: SurrogateCache | None = None) -> None:
        self.db = db
        self.cache = cache if cache is not None else SurrogateCache()

    def load(
        self, session: Session, principal: Principal, reference: str, robot: Robot
    ) -> Surrogate:
        """:func:`load` with this app's cache."""
        return load(session, principal, reference, robot, cache=self.cache)

    async def for_request(self, principal: Principal, reference: str, robot: Robot) -> Surrogate:
        """:func:`load` in the thread pool (a session of its own), so that the event loop keeps
        answering."""

        def from_database() -> Surrogate:
            with self.db.read_session() as session:
                return self.load(session, principal, reference, robot)

        return await run_in_threadpool(from_database)
