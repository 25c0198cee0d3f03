"""Issue 23, item 10: the bootstrap key is marked by a flag (`api_keys.bootstrap`), so a restart
with a new `CDPR_BOOTSTRAP_TOKEN` revokes the previous bootstrap key and no key that merely
carries its label."""

from __future__ import annotations

from collections.abc import Callable

from starlette.testclient import TestClient

from service.db.engine import Database
from service.keys import repository
from service.keys import service as keys_service
from service.kit.security import generate_token, hash_token


def me(client: TestClient, token: str) -> int:
    return client.get("/api/v1/me", headers={"Authorization": f"Bearer {token}"}).status_code


def test_a_key_labelled_like_the_bootstrap_key_survives_a_rotation(
    make_client: Callable[..., TestClient], database: Database
) -> None:
    first, second = generate_token(), generate_token()
    client = make_client(bootstrap_token=first)
    assert me(client, first) == 200
    # Made through the API by an admin, in team `default`, with the bootstrap key's label.
    made = client.post(
        "/api/v1/keys",
        json={"scope": "admin", "label": keys_service.BOOTSTRAP_LABEL},
        headers={"Authorization": f"Bearer {first}"},
    )
    assert made.status_code == 201, made.text
    lookalike = made.json()["token"]
    with database.write_session() as session:
        generated_lookalike = keys_service.create_key(
            session,
            team_name=keys_service.DEFAULT_TEAM,
            scope="admin",
            label=keys_service.GENERATED_LABEL,
        ).token
    client = make_client(bootstrap_token=second)  # a restart with a rotated token
    assert me(client, second) == 200 and me(client, first) == 401
    assert me(client, lookalike) == 200
    keys_service.rotate_generated_token(database)
    keys_service.rotate_generated_token(database)
    assert me(client, generated_lookalike) == 200
    with database.read_session() as session:
        env_keys = repository.active_bootstrap_keys(session, kind=keys_service.BOOTSTRAP_ENV)
        generated = repository.active_bootstrap_keys(session, kind=keys_service.BOOTSTRAP_GENERATED)
    assert len(env_keys) == 1 and len(generated) == 1
    # Leave team `default` as other tests expect it: the two lookalikes revoked.
    for token in (lookalike, generated_lookalike):
        with database.read_session() as session:
            key = repository.key_by_hash(session, hash_token(token))
        assert key is not None
        keys_service.revoke_any_key(database, key.id)
