"""API keys of the caller's team (admin scope), and who the caller is."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path

from service.db.deps import SessionDep, WriteSessionDep
from service.db.tables import ApiKey, iso
from service.keys import service
from service.keys.deps import AdminPrincipal, AuthenticatedRoute, PrincipalCacheDep, ReadPrincipal
from service.keys.schemas import KeyCreate, KeyCreated, KeyPublic, Me
from service.kit.responses import FastJSONResponse, problem_responses
from service.kit.security import Principal

router = APIRouter(prefix="/api/v1", tags=["auth"], route_class=AuthenticatedRoute)


def _public(key: ApiKey, principal: Principal) -> dict[str, Any]:
    return {
        "id": key.id,
        "team": principal.team_name,
        "scope": key.scope,
        "label": key.label,
        "created_at": iso(key.created_at),
        "revoked_at": iso(key.revoked_at),
    }


@router.get("/me", response_model=Me, responses=problem_responses(401))
async def me(principal: ReadPrincipal) -> FastJSONResponse:
    """The team and scope of the token used."""
    return FastJSONResponse(
        {"team": principal.team_name, "scope": principal.scope, "key_id": principal.key_id}
    )


@router.post(
    "/keys",
    status_code=201,
    response_model=KeyCreated,
    responses=problem_responses(400, 401, 403, 422),
)
def create_key(
    body: KeyCreate, principal: AdminPrincipal, session: WriteSessionDep
) -> FastJSONResponse:
    """A new token for the caller's team; the answer is the only time it is shown."""
    created = service.create_key(
        session, team_name=principal.team_name, scope=body.scope, label=body.label
    )
    return FastJSONResponse(
        {**_public(created.key, principal), "token": created.token},
        status_code=201,
        headers={"Cache-Control": "no-store"},  # it carries the token
    )


@router.get("/keys", response_model=list[KeyPublic], responses=problem_responses(401, 403))
def list_keys(principal: AdminPrincipal, session: SessionDep) -> FastJSONResponse:
    """The team's keys, revoked ones too (never their tokens, which are not stored)."""
    return FastJSONResponse(
        [_public(key, principal) for key in service.list_keys(session, principal)]
    )


@router.delete(
    "/keys/{key_id}", response_model=KeyPublic, responses=problem_responses(401, 403, 404, 422)
)
def revoke_key(
    key_id: Annotated[
        str,
        Path(
            max_length=64, pattern=r"^[A-Za-z0-9-]+$", description="The key's `id` (not its token)"
        ),
    ],
    principal: AdminPrincipal,
    session: WriteSessionDep,
    principals: PrincipalCacheDep,
) -> FastJSONResponse:
    """Revoke a key; other processes stop accepting it within CDPR_AUTH_CACHE_SECONDS."""
    key = service.revoke_key(session, principal, key_id)
    principals.clear()
    return FastJSONResponse(_public(key, principal))
