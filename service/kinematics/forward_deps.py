"""What the FK route needs: the IK route's call (a read token, the robot revision, the app's
limits), resolved by the same shared helper, and the app's FK batcher (:data:`FK_BATCHER`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request

from service.kinematics.deps import IKCall, get_ik_call
from service.kinematics.forward import FKBatcher
from service.kit.state import StateKey
from service.robots.schemas import RobotRef

FK_BATCHER: StateKey[FKBatcher] = StateKey("FK batcher")


@dataclass(frozen=True)
class FKCall:
    """The IK route's call and the FK batcher."""

    ik: IKCall
    batcher: FKBatcher


async def get_fk_call(robot_id: RobotRef, request: Request) -> FKCall:
    call = await get_ik_call(robot_id, request)
    return FKCall(ik=call, batcher=FK_BATCHER.of(request.app))


FKCallDep = Annotated[FKCall, Depends(get_fk_call)]
