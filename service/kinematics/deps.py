"""What the IK route needs, resolved by one typed dependency.

The route is the hot path, and FastAPI's resolution of each dependency costs about as much as
a small request's own code in the service: measured with ``bench/http.py --against --asgi``,
the principal, the robot and the app's IK objects as four dependencies cost about 5 % more CPU
per single-pose request than before they were dependencies; as this one, no measurable cost.
It is built from the same pieces as ``ReadPrincipal`` and ``RobotDep``, called directly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request

from service.keys.deps import require_read
from service.kinematics.batching import IKBatcher
from service.kit.security import Principal
from service.kit.settings import Settings
from service.kit.state import StateKey
from service.models.surrogates import Surrogates
from service.robots.deps import load_robot
from service.robots.schemas import RobotRef
from service.robots.service import LoadedRobot


@dataclass(frozen=True)
class IKServices:
    """The app's objects of the IK route (:data:`IK_SERVICES`)."""

    settings: Settings  # the request limits
    batcher: IKBatcher  # small requests that arrive together share one core call
    surrogates: Surrogates


IK_SERVICES: StateKey[IKServices] = StateKey("IK services")


@dataclass(frozen=True)
class IKCall:
    """Who calls (a read token), which robot revision, and the app's IK objects."""

    principal: Principal
    loaded: LoadedRobot
    services: IKServices


async def ik_call(request: Request, robot_id: str) -> IKCall:
    """The principal (a read token), the robot and the app's IK objects of ``request`` (and
    of each message of an IK stream, service.kinematics.stream)."""
    # Checked already, before the body was read, by the route class (service.kit.routing).
    principal = getattr(request.state, "principal", None) or await require_read(request)
    loaded = await load_robot(request, principal, robot_id)
    return IKCall(principal=principal, loaded=loaded, services=IK_SERVICES.of(request.app))


async def get_ik_call(robot_id: RobotRef, request: Request) -> IKCall:
    return await ik_call(request, robot_id)


IKCallDep = Annotated[IKCall, Depends(get_ik_call)]
