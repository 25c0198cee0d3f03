"""Bodies of the API key routes."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from service.kit.schemas import StrictModel
from service.kit.security import Scope


class KeyCreate(StrictModel):
    scope: Scope = "read"
    label: str = Field(default="", max_length=128, pattern=r"^[^\x00-\x1f\x7f]*$",
                       description="What the key is for (no control characters)")


class KeyPublic(BaseModel):
    id: str
    team: str
    scope: Scope
    label: str
    created_at: datetime
    revoked_at: datetime | None


class KeyCreated(KeyPublic):
    token: str = Field(description="Shown once; only its hash is stored")


class Me(BaseModel):
    team: str
    scope: Scope
    key_id: str | None
