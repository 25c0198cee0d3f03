"""Issue 23, item 11 (the server's parts): a body of too many JSON values is refused before it
is parsed (time and memory bounded), the answer carrying a new token is not cached, and every
answer says `nosniff`."""

from __future__ import annotations

import time
import tracemalloc
from collections.abc import Callable
from typing import Any

from service.kit.routing import OFF_LOOP_BYTES, count_values
from tests.service.conftest import Team, assert_problem


def test_post_keys_is_not_cached_and_answers_are_nosniff(
    client: Any, team: Team, make_client: Callable[..., Any]
) -> None:
    created = client.post("/api/v1/keys", json={"scope": "read"}, headers=team.headers("admin"))
    assert created.status_code == 201, created.text
    assert "token" in created.json()
    assert created.headers["cache-control"] == "no-store"
    assert created.headers["x-content-type-options"] == "nosniff"
    listed = client.get("/api/v1/robots", headers=team.headers("read"))
    assert listed.status_code == 200 and listed.headers["x-content-type-options"] == "nosniff"
    problem = client.get("/api/v1/robots")  # 401 problem+json
    assert problem.status_code == 401
    assert problem.headers["x-content-type-options"] == "nosniff"
    assert client.get("/healthz").headers["x-content-type-options"] == "nosniff"
    # Once, also where a route sets it itself (the dashboard's page and assets).
    for path in ("/healthz", "/", "/api/v1/robots"):
        answer = client.get(path, headers=team.headers("read"))
        assert answer.headers.get_list("x-content-type-options") == ["nosniff"], path


def _poses_body(n: int) -> bytes:
    return ('{"poses": [' + ",".join(["[0.12,0.34,1.5]"] * n) + "]}").encode()


def test_a_body_of_too_many_values_is_413_before_it_is_parsed(
    make_client: Callable[..., Any], team: Team, robot_body: dict[str, Any]
) -> None:
    limit = 100_000
    client = make_client(max_body_values=limit)
    robot = client.post("/api/v1/robots", json=robot_body, headers=team.headers("write"))
    ik = f"/api/v1/robots/{robot.json()['id']}/ik"
    headers = {**team.headers("read"), "Content-Type": "application/json"}
    big = _poses_body(200_000)  # 800,000 values, 3.2 MB
    assert len(big) > OFF_LOOP_BYTES and count_values(big) > limit
    tracemalloc.start()
    try:
        start = time.monotonic()
        answer = client.post(ik, content=big, headers=headers)
        seconds = time.monotonic() - start
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    problem = assert_problem(answer, 413)
    assert "CDPR_MAX_BODY_VALUES" in problem["detail"], problem
    print(
        f"{len(big) / 1e6:.1f} MB body of 800,000 values: 413 after {seconds:.3f} s, "
        f"peak traced memory {peak / 1e6:.1f} MB"
    )
    # Parsed, it would make ~60 MB of objects; refused, nothing but the body's copies.
    assert peak < 4 * len(big), peak
    # A body within the count is parsed and solved as before.
    small = _poses_body(20_000)
    assert len(small) > OFF_LOOP_BYTES and count_values(small) <= limit
    solved = client.post(ik, content=small, headers=headers)
    assert solved.status_code == 200, solved.text[:300]
    assert solved.json()["n_poses"] == 20_000
