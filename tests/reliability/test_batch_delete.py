"""Issue 23, item 11: trajectory batches and their artifacts can be deleted (a 400k-node batch
stores 459 MB). Deleting a job's artifacts frees their rows; deleting a batch removes the job
too; a running batch loses its lease (its worker stores nothing)."""

from __future__ import annotations

from collections.abc import Callable

from starlette.testclient import TestClient

from service.db.engine import Database
from service.jobs import repository
from tests.service.conftest import JobQueue, Team, assert_problem

BATCH = {"paths": [{"name": "e", "path": {"type": "ellipse", "nodes": 6}}]}


def _batch(client: TestClient, team: Team) -> str:
    client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    submitted = client.post(
        "/api/v1/robots/paper/trajectories/batches", json=BATCH, headers=team.headers("write")
    )
    assert submitted.status_code == 202, submitted.text
    return str(submitted.json()["job_id"])


def test_deleting_artifacts_then_the_batch(
    client: TestClient, team: Team, make_team: Callable[[], Team], job_queue: JobQueue
) -> None:
    job_id = _batch(client, team)
    assert job_queue.run() == {job_id: "succeeded"}
    url = f"/api/v1/jobs/{job_id}"
    listed = client.get(url + "/artifacts", headers=team.headers("read")).json()["items"]
    stored = sum(item["bytes"] for item in listed)
    assert len(listed) == 2 and stored > 0
    assert_problem(client.delete(url + "/artifacts", headers=team.headers("read")), 403)
    assert_problem(client.delete(url + "/artifacts", headers=make_team().headers("write")), 404)
    assert_problem(client.delete(url[:-28] + "/artifacts", headers=team.headers("write")), 422)
    deleted = client.delete(url + "/artifacts", headers=team.headers("write"))
    assert deleted.status_code == 200, deleted.text
    assert deleted.json() == {"id": job_id, "artifacts_deleted": 2, "bytes_freed": stored}
    assert client.get(url + "/artifacts", headers=team.headers("read")).json()["items"] == []
    assert_problem(client.get(url + "/artifacts/results.csv", headers=team.headers("read")), 404)
    job = client.get(url, headers=team.headers("read")).json()
    assert job["status"] == "succeeded" and job["result"]["artifacts"] == {}
    gone = client.delete(url, headers=team.headers("write"))
    assert gone.status_code == 200 and gone.json()["artifacts_deleted"] == 0
    assert_problem(client.get(url, headers=team.headers("read")), 404)


def test_a_running_batch_deleted_stores_nothing(
    client: TestClient, team: Team, database: Database, job_queue: JobQueue
) -> None:
    job_id = _batch(client, team)
    job_queue.pending.clear()
    claim = repository.claim(database, job_id, "worker")
    assert claim is not None
    assert_problem(
        client.delete(f"/api/v1/jobs/{job_id}/artifacts", headers=team.headers("write")), 409
    )
    assert client.delete(f"/api/v1/jobs/{job_id}", headers=team.headers("write")).status_code == 200
    assert repository.heartbeat(database, job_id, claim.lease) == "lost"
    assert not repository.finish(database, job_id, claim.lease, lambda session: {"late": True})


def test_only_batches_are_deleted_this_way(
    client: TestClient, team: Team, job_queue: JobQueue
) -> None:
    client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    made = client.post(
        "/api/v1/robots/paper/datasets", json={"n_train": 4}, headers=team.headers("write")
    )
    assert made.status_code == 202, made.text
    job_id = made.json()["job_id"]
    assert_problem(client.delete(f"/api/v1/jobs/{job_id}", headers=team.headers("write")), 409)
    job_queue.run()
