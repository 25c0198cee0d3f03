"""The calling principal as a typed dependency, with the scope a route needs."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request
from starlette.concurrency import run_in_threadpool

from service.db.deps import database_of
from service.db.engine import Database
from service.keys import service as keys_service
from service.kit.deps import SETTINGS
from service.kit.errors import Forbidden, Unauthenticated
from service.kit.routing import json_route
from service.kit.security import Principal, PrincipalCache, Scope, hash_token
from service.kit.state import StateKey


@dataclass
class DefaultPrincipal:
    """The principal of every request while auth is off, read from the database once."""

    principal: Principal | None = None


PRINCIPAL_CACHE: StateKey[PrincipalCache] = StateKey("principal cache")
DEFAULT_PRINCIPAL: StateKey[DefaultPrincipal] = StateKey("default principal")


def _bearer_token(request: Request) -> str:
    header = request.headers.get("authorization")
    if not header:
        raise Unauthenticated("send `Authorization: Bearer <token>`")
    kind, _, token = header.partition(" ")
    token = token.strip()
    if kind.lower() != "bearer" or not token:
        raise Unauthenticated("the Authorization header must be `Bearer <token>`")
    return token


def principal_cache_of(request: Request) -> PrincipalCache:
    return PRINCIPAL_CACHE.of(request.app)


async def get_principal(request: Request) -> Principal:
    # Authenticated once per request: the route class checks the token before the body is
    # read (AuthenticatedRoute) and keeps the principal; the scope dependency reuses it.
    known: Principal | None = getattr(request.state, "principal", None)
    if known is not None:
        return known
    settings = SETTINGS.of(request.app)
    db = database_of(request)
    if not settings.auth_enabled:
        default = DEFAULT_PRINCIPAL.of(request.app)
        if default.principal is None:
            default.principal = await run_in_threadpool(_default_principal, db)
        return default.principal
    token = _bearer_token(request)
    token_hash = hash_token(token)
    cache = principal_cache_of(request)
    principal = cache.get(token_hash)
    if principal is None:
        principal = await run_in_threadpool(_authenticate, db, token)
        if principal is None:
            raise Unauthenticated("unknown or revoked token")
        cache.put(token_hash, principal)
    return principal


def _authenticate(db: Database, token: str) -> Principal | None:
    with db.read_session() as session:
        return keys_service.authenticate(session, token)


def _default_principal(db: Database) -> Principal:
    with db.write_session() as session:
        return keys_service.default_principal(session)


def require(scope: Scope) -> Callable[..., Awaitable[Principal]]:
    """A dependency that yields the principal if its token has at least ``scope``."""

    # Takes the request itself rather than depending on get_principal: one dependency level
    # less on every request.
    async def dependency(request: Request) -> Principal:
        principal = await get_principal(request)
        if not principal.allows(scope):
            raise Forbidden(
                f"this needs a token with scope `{scope}` or above; yours is `{principal.scope}`"
            )
        return principal

    dependency.__name__ = f"require_{scope}"
    return dependency


require_read = require("read")
ReadPrincipal = Annotated[Principal, Depends(require_read)]
WritePrincipal = Annotated[Principal, Depends(require("write"))]
AdminPrincipal = Annotated[Principal, Depends(require("admin"))]


async def get_principal_cache(request: Request) -> PrincipalCache:
    return principal_cache_of(request)


PrincipalCacheDep = Annotated[PrincipalCache, Depends(get_principal_cache)]


# The route class of every API router: the token is authenticated (401) before the body is read,
# so an anonymous client cannot make the service read, buffer or parse a large body; the scope
# is checked by each route's own dependency (403).
AuthenticatedRoute = json_route(get_principal)
