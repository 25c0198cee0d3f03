"""DELETE archives a robot; PUT and PATCH make new revisions."""

from __future__ import annotations

from typing import Any

from starlette.testclient import TestClient

from tests.service.conftest import Team, assert_problem


def test_archive_hides_the_robot_and_refuses_new_work(
    client: TestClient, team: Team, robot_body: dict[str, Any]
) -> None:
    write = team.headers("write")
    first = client.post("/api/v1/robots", json=robot_body, headers=write).json()
    # Solved once by id: the process caches this revision, archiving must drop it.
    assert client.post(
        f"/api/v1/robots/{first['id']}/ik", json={"poses": [[0, 0, 1]]}, headers=write
    ).json()["status"] == ["ok"]
    answer = client.delete("/api/v1/robots/paper-copy", headers=write)
    assert answer.status_code == 200, answer.text
    assert answer.json()["archived_at"] is not None
    names = [r["name"] for r in client.get("/api/v1/robots", headers=write).json()["items"]]
    assert "paper-copy" not in names
    listed = client.get("/api/v1/robots?archived=true", headers=write).json()["items"]
    assert "paper-copy" in [r["name"] for r in listed]
    # Still readable.
    assert client.get(f"/api/v1/robots/{first['id']}", headers=write).status_code == 200
    for reference in (first["id"], "paper-copy"):
        refused = client.post(
            f"/api/v1/robots/{reference}/ik", json={"poses": [[0, 0, 1]]}, headers=write
        )
        problem = assert_problem(refused, 409)
        assert "paper-copy" in problem["detail"] and "archived" in problem["detail"]
    refused = client.post("/api/v1/robots/paper-copy/datasets", json={"n_train": 10}, headers=write)
    assert_problem(refused, 409)
    training = {"name": "copy-sag", "robot_id": "paper-copy", "dataset_id": first["id"]}
    assert_problem(client.post("/api/v1/models", json=training, headers=write), 409)
    # Idempotent.
    again = client.delete("/api/v1/robots/paper-copy", headers=write)
    assert again.json()["archived_at"] == answer.json()["archived_at"]
    # Registering the name again makes an active revision; the archived ones stay archived.
    restored = client.post("/api/v1/robots", json=robot_body, headers=write).json()
    assert restored["revision"] == 2 and restored["archived_at"] is None
    ik = client.post("/api/v1/robots/paper-copy/ik", json={"poses": [[0, 0, 1]]}, headers=write)
    assert ik.status_code == 200
    old = client.post(
        f"/api/v1/robots/{first['id']}/ik", json={"poses": [[0, 0, 1]]}, headers=write
    )
    assert_problem(old, 409)
    assert_problem(client.delete("/api/v1/robots/no-such", headers=write), 404)


def test_put_and_patch_make_a_revision_only_when_something_changes(
    client: TestClient, team: Team, robot_body: dict[str, Any]
) -> None:
    write = team.headers("write")
    assert_problem(client.put("/api/v1/robots/paper-copy", json=robot_body, headers=write), 404)
    created = client.post("/api/v1/robots", json=robot_body, headers=write)
    assert created.status_code == 201 and created.json()["revision"] == 1
    same = client.put("/api/v1/robots/paper-copy", json=robot_body, headers=write)
    assert same.status_code == 200 and same.json()["id"] == created.json()["id"]
    patched = client.patch(
        "/api/v1/robots/paper-copy", json={"end_effector_mass": 120}, headers=write
    )
    assert patched.status_code == 201, patched.text
    assert patched.json()["revision"] == 2 and patched.json()["end_effector_mass"] == 120
    assert patched.json()["anchors"] == created.json()["anchors"]
    bad = client.patch(
        "/api/v1/robots/paper-copy",
        json={"cable": {"linear_density": 300}},
        headers=write,
    )
    assert_problem(bad, 422, field="cable.linear_density")
    assert_problem(
        client.patch("/api/v1/robots/nothing-here", json={"gravity": 9.8}, headers=write), 404
    )
    renamed = dict(robot_body, name="other")
    assert_problem(
        client.put("/api/v1/robots/paper-copy", json=renamed, headers=write), 422, field="name"
    )


def test_every_route_that_refuses_an_archived_robot_documents_its_409(client: TestClient) -> None:
    # Found by schemathesis: an archived robot's 409 was undocumented on the routes that take
    # new work for a robot (an answer a client could not read from the OpenAPI document).
    paths = client.get("/openapi.json").json()["paths"]
    new_work = [
        ("post", "/api/v1/robots/{robot_id}/ik"),
        ("post", "/api/v1/robots/{robot_id}/fk"),
        ("get", "/api/v1/robots/{robot_id}/workspace"),
        ("post", "/api/v1/robots/{robot_id}/trajectories/evaluate"),
        ("post", "/api/v1/robots/{robot_id}/trajectories/batches"),
        ("post", "/api/v1/robots/{robot_id}/datasets"),
        ("post", "/api/v1/robots/{robot_id}/datasets/upload"),
        ("post", "/api/v1/models"),
    ]
    missing = [(m, p) for m, p in new_work if "409" not in paths[p][m]["responses"]]
    assert missing == []
