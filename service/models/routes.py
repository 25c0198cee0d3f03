"""HTTP routes of the model registry."""

from __future__ import annotations

from fastapi import APIRouter

from service.routing import FastJSONRoute

router = APIRouter(prefix="/api/v1/models", tags=["models"], route_class=FastJSONRoute)
