"""Scoring a version again (`POST /models/{name}/versions/{version}/score`, `cdpr-sag models
score`): a version registered before scores existed gets one; 409 while a job scores it or
once scored unless `force`."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from starlette.testclient import TestClient
from typer.testing import CliRunner

from cdpr_cli import app
from cdpr_cli import client as cli_client
from service.db.engine import Database
from service.db.tables import ModelVersion
from tests.service.conftest import JobQueue, Team, assert_problem
from tests.service.test_models_gate import TINY, add_dataset, train


def test_a_version_without_a_score_is_scored_by_a_job_and_again_only_when_forced(
    client: TestClient,
    team: Team,
    job_queue: JobQueue,
    database: Database,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    write, read = team.headers("write"), team.headers("read")
    paper_id = client.post("/api/v1/robots/presets/paper", headers=write).json()["id"]
    trained = train(
        client,
        team,
        job_queue,
        add_dataset(database, paper_id, "lp", n_train=120, n_check=60),
        TINY,
    )
    first = trained["metrics"]["position_error"]
    assert first["status"] == "scored"
    # As a version registered before scores existed: no `position_error`.
    with database.write() as session:
        row = session.get(ModelVersion, trained["id"])
        assert row is not None
        row.metrics = {k: v for k, v in row.metrics.items() if k != "position_error"}
    path = f"/api/v1/models/sag/versions/{trained['version']}"
    assert client.get(path, headers=read).json()["gate"] is None

    assert_problem(client.post(f"{path}/score", headers=read), 403)
    assert_problem(client.post("/api/v1/models/sag/versions/99/score", headers=write), 404)
    submitted = client.post(f"{path}/score", headers=write)
    assert submitted.status_code == 202, submitted.text
    job_id = submitted.json()["job_id"]
    assert submitted.json() == {
        "job_id": job_id,
        "name": "sag",
        "version": trained["version"],
        "model_version_id": trained["id"],
    }
    pending = client.get(path, headers=read).json()["metrics"]["position_error"]
    assert pending == {"status": "pending", "job_id": job_id}
    # While its job is queued, even a forced request is refused.
    busy = assert_problem(client.post(f"{path}/score", json={"force": True}, headers=write), 409)
    assert job_id in busy["detail"]

    job_queue.run()
    job = client.get(f"/api/v1/jobs/{job_id}", headers=read).json()
    assert job["status"] == "succeeded" and job["kind"] == "scoring", job
    assert job["params"]["model_version_id"] == trained["id"] and job["result"]["scored"] is True
    again = client.get(path, headers=read).json()
    score = again["metrics"]["position_error"]
    assert score["status"] == "scored" and again["gate"] == score["gate"]
    # The same version, dataset and physics: the score the training's job measured.
    assert score["poses"] == first["poses"] and score["paths"] == first["paths"]

    refused = assert_problem(client.post(f"{path}/score", headers=write), 409, field="force")
    assert "force" in refused["detail"]
    forced = client.post(f"{path}/score", json={"force": True}, headers=write)
    assert forced.status_code == 202, forced.text
    # The score and its gate stay until the new job replaces them.
    kept = client.get(path, headers=read).json()
    assert kept["metrics"]["position_error"]["status"] == "scored" and kept["gate"] is not None
    job_queue.run()
    assert (
        client.get(f"/api/v1/jobs/{forced.json()['job_id']}", headers=read).json()["status"]
        == "succeeded"
    )

    # The CLI: refused without --force (exit 1, saying why), a job id with it.
    @contextmanager
    def in_process(url: str | None, token: str | None) -> Iterator[cli_client.Service]:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        yield cli_client.Service(
            TestClient(client.app, base_url="http://testserver/api/v1", headers=headers)
        )

    monkeypatch.setattr(cli_client, "service_client", in_process)
    env = {"CDPR_TOKEN": team.tokens["write"]}
    runner = CliRunner()
    no = runner.invoke(app, ["models", "score", "sag", str(trained["version"])], env=env)
    assert no.exit_code == 1 and "force" in no.output, no.output
    yes = runner.invoke(
        app, ["models", "score", "sag", str(trained["version"]), "--force"], env=env
    )
    assert yes.exit_code == 0, yes.output
    cli_job = yes.stdout.strip().splitlines()[-1]
    assert client.get(f"/api/v1/jobs/{cli_job}", headers=read).json()["kind"] == "scoring"
    job_queue.run()
