"""HTTP routes of datasets."""

from __future__ import annotations

from fastapi import APIRouter

from service.routing import FastJSONRoute

router = APIRouter(prefix="/api/v1", tags=["datasets"], route_class=FastJSONRoute)
