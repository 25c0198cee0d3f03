"""Every list route pages alike: one default, one bound, one answer shape."""

from __future__ import annotations

import pytest
from starlette.testclient import TestClient

from tests.service.conftest import Team, assert_problem

LISTS = ["/api/v1/robots", "/api/v1/datasets", "/api/v1/jobs", "/api/v1/models"]


@pytest.mark.parametrize("path", LISTS)
def test_list_routes_share_the_default_the_bounds_and_the_answer(
    client: TestClient, team: Team, path: str
) -> None:
    headers = team.headers("read")
    body = client.get(path, headers=headers).json()
    assert set(body) == {"items", "total", "limit", "offset"}
    assert (body["limit"], body["offset"], body["total"], body["items"]) == (100, 0, 0, [])
    assert (
        client.get(path, params={"limit": 500, "offset": 7}, headers=headers).json()["limit"] == 500
    )
    assert_problem(client.get(path, params={"limit": 0}, headers=headers), 422, field="limit")
    assert_problem(client.get(path, params={"limit": 501}, headers=headers), 422, field="limit")
    assert_problem(client.get(path, params={"offset": -1}, headers=headers), 422, field="offset")


def test_a_page_and_its_total_come_from_the_same_query(client: TestClient, team: Team) -> None:
    headers = team.headers("write")
    for name in ("a", "b", "c"):
        for _ in range(2):  # two revisions each: the list holds the latest of every name
            client.post("/api/v1/robots/presets/paper", params={"name": name}, headers=headers)
    page = client.get("/api/v1/robots", params={"limit": 2, "offset": 1}, headers=headers).json()
    assert page["total"] == 3 and [item["name"] for item in page["items"]] == ["b", "c"]
    assert all(item["revision"] == 2 for item in page["items"])
    versions = client.get(
        "/api/v1/robots", params={"name": "a", "limit": 1}, headers=headers
    ).json()
    assert versions["total"] == 2 and [item["revision"] for item in versions["items"]] == [1]
