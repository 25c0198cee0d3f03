"""Bodies of the API key routes."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from service.kit.schemas import StrictModel
from service.kit.security import Scope


class KeyCreate(StrictModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"scope": "read", "label": "dashboard on the lab PC"},
                {"scope": "write", "label": "nightly training script"},
            ]
        }
    )

    scope: Scope = Field(
        default="read",
        description="`read` < `write` < `admin` (docs/api.md lists what each may do)",
    )
    label: str = Field(
        default="",
        max_length=128,
        pattern=r"^[^\x00-\x1f\x7f]*$",
        description="What the key is for (no control characters)",
    )


class KeyPublic(BaseModel):
    id: str = Field(
        description="The key's id (not the token): `DELETE /api/v1/keys/{key_id}` revokes it"
    )
    team: str = Field(description="The team the key belongs to")
    scope: Scope = Field(description="`read`, `write` or `admin`")
    label: str = Field(description="What the key is for")
    created_at: datetime = Field(description="When it was made (UTC)")
    revoked_at: datetime | None = Field(description="When it was revoked (null: it works)")


class KeyCreated(KeyPublic):
    token: str = Field(description="Shown once; only its hash is stored")


class Me(BaseModel):
    team: str = Field(description="The team of the token used")
    scope: Scope = Field(description="Its scope: `read`, `write` or `admin`")
    key_id: str | None = Field(description="Its key's id (null with CDPR_AUTH=off: no token)")
