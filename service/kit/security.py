"""Bearer tokens: generation, hashing, scopes and the per-request principal.

Tokens carry 256 random bits, so a single SHA-256 is a sufficient one-way hash (no salt or
slow KDF is needed against guessing); only the hash is stored. A verified token is trusted for
``CDPR_AUTH_CACHE_SECONDS`` by the process that verified it, so the hot path needs no query;
a revoked token therefore stops working within that time.
"""

from __future__ import annotations

import hashlib
import secrets
import threading
import time
from dataclasses import dataclass
from typing import Literal

Scope = Literal["read", "write", "admin"]
SCOPES: tuple[Scope, ...] = ("read", "write", "admin")
_RANK = {scope: rank for rank, scope in enumerate(SCOPES)}
TOKEN_PREFIX = "cdpr_"


def generate_token() -> str:
    return TOKEN_PREFIX + secrets.token_urlsafe(32)


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class Principal:
    """Who is calling: a team and the scope of the token used."""

    team_id: str
    team_name: str
    scope: Scope
    key_id: str | None

    @classmethod
    def system(cls, team_id: str, team_name: str = "", *, scope: Scope = "admin") -> Principal:
        """The team itself, for a caller inside the service that holds no token: a job, the
        CLI, the bootstrap, every request when auth is off."""
        return cls(team_id=team_id, team_name=team_name, scope=scope, key_id=None)

    def allows(self, needed: Scope) -> bool:
        return _RANK[self.scope] >= _RANK[needed]


class PrincipalCache:
    """token hash -> (principal, expiry); bounded, thread-safe."""

    def __init__(self, ttl_seconds: float, max_entries: int = 10_000) -> None:
        self.ttl = ttl_seconds
        self.max_entries = max_entries
        self._entries: dict[str, tuple[Principal, float]] = {}
        self._lock = threading.Lock()

    def get(self, token_hash: str) -> Principal | None:
        if self.ttl <= 0:
            return None
        entry = self._entries.get(token_hash)
        if entry is None or entry[1] < time.monotonic():
            return None
        return entry[0]

    def put(self, token_hash: str, principal: Principal) -> None:
        if self.ttl <= 0:
            return
        with self._lock:
            if len(self._entries) >= self.max_entries:
                self._entries.clear()
            self._entries[token_hash] = (principal, time.monotonic() + self.ttl)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
