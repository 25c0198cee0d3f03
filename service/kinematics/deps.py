"""What the kinematics routes need, resolved by one typed dependency: who calls, which robot
revision, and the app's kinematics objects (:data:`KINEMATICS`).

``ik`` and ``fk`` share it, and so does each message of the IK stream. The routes are the hot
path, where each FastAPI dependency costs about as much as a small request's own code in the
service, so it is one dependency, built from the same pieces as ``ReadPrincipal`` and
``RobotDep`` called directly (docs/benchmarks.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
from fastapi import Depends, Request

from cdpr.forward import FKResult
from cdpr.statics import IKResult
from service.keys.deps import require_read
from service.kinematics.batching import Batcher
from service.kinematics.fk.schemas import FKRequest
from service.kinematics.ik.schemas import IKRequest
from service.kit.errors import PayloadTooLarge
from service.kit.security import Principal
from service.kit.settings import Settings
from service.kit.state import StateKey
from service.models.surrogates import Surrogates
from service.robots.deps import load_robot
from service.robots.schemas import RobotRef
from service.robots.service import LoadedRobot

IKBatcher = Batcher[IKRequest, np.ndarray, IKResult]
FKSets = tuple[np.ndarray, np.ndarray | None]  # an fk request's lengths (n, m), starts (n, 3|6)
FKBatcher = Batcher[FKRequest, FKSets, FKResult]


@dataclass(frozen=True)
class KinematicsServices:
    """The app's objects of the kinematics routes (:data:`KINEMATICS`)."""

    settings: Settings  # the request limits
    ik_batcher: IKBatcher  # small requests that arrive together share one core call
    fk_batcher: FKBatcher
    surrogates: Surrogates


KINEMATICS: StateKey[KinematicsServices] = StateKey("kinematics services")


@dataclass(frozen=True)
class KinematicsCall:
    """Who calls (a read token), which robot revision, and the app's kinematics objects."""

    principal: Principal
    loaded: LoadedRobot
    services: KinematicsServices

    def check_size(self, field: str, noun: str, n: int) -> None:
        """413 beyond the request limits: ``n`` rows of ``field`` (``noun``: what a row is),
        and rows x the robot's cables."""
        settings = self.services.settings
        if n > settings.max_poses:
            raise PayloadTooLarge(
                f"`{field}` holds {n} {noun}; the limit per request is {settings.max_poses}"
            )
        n_cables = self.loaded.robot.n_cables
        cells = n * n_cables
        if cells > settings.max_pose_cables:
            raise PayloadTooLarge(
                f"`{field}` x cables is {n} x {n_cables} = {cells}; the limit "
                f"per request is {settings.max_pose_cables} (CDPR_MAX_POSE_CABLES)"
            )


async def kinematics_call(request: Request, robot_id: str) -> KinematicsCall:
    """The principal (a read token), the robot and the app's kinematics objects of ``request``
    (and of each message of an IK stream, service.kinematics.stream)."""
    # Checked already, before the body was read, by the route class (service.kit.routing).
    principal = getattr(request.state, "principal", None) or await require_read(request)
    loaded = await load_robot(request, principal, robot_id)
    return KinematicsCall(principal=principal, loaded=loaded, services=KINEMATICS.of(request.app))


async def get_kinematics_call(robot_id: RobotRef, request: Request) -> KinematicsCall:
    return await kinematics_call(request, robot_id)


KinematicsCallDep = Annotated[KinematicsCall, Depends(get_kinematics_call)]
