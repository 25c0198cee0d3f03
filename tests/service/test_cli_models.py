"""`cdpr-sag models …` against the app (in process): list, show, compare ranked at the
effector, alias refused by the gate and forced, export with physics (and `ik --surrogate` of
that file solving with it), import."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from starlette.testclient import TestClient
from typer.testing import CliRunner

from cdpr_cli import app
from cdpr_cli import client as cli_client
from service.db.engine import Database
from tests.service.conftest import JobQueue, Team
from tests.service.test_models_gate import TINY, add_dataset, train

runner = CliRunner()


def test_models_commands(
    client: TestClient,
    team: Team,
    job_queue: JobQueue,
    database: Database,
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
) -> None:
    paper_id = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()[
        "id"
    ]
    train(
        client,
        team,
        job_queue,
        add_dataset(database, paper_id, "min_norm", n_train=400, n_check=150),
        {},
    )
    train(
        client,
        team,
        job_queue,
        add_dataset(database, paper_id, "lp", n_train=120, n_check=60),
        TINY,
    )

    @contextmanager
    def in_process(url: str | None, token: str | None) -> Iterator[cli_client.Service]:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        yield cli_client.Service(
            TestClient(client.app, base_url="http://testserver/api/v1", headers=headers)
        )

    monkeypatch.setattr(cli_client, "service_client", in_process)
    env = {"CDPR_TOKEN": team.tokens["write"]}

    def run(*args: str) -> object:
        return runner.invoke(app, ["models", *args], env=env)

    listed = run("list")
    assert listed.exit_code == 0, listed.output
    assert "sag" in listed.stdout and "robot paper" in listed.stdout and "latest 2" in listed.stdout

    shown = run("show", "sag", "1")
    assert shown.exit_code == 0, shown.output
    assert "catenary/min_norm/decoupled" in shown.stdout
    assert "no worse than straight cables" in shown.stdout
    assert "closed_curve" in shown.stdout and "table_ii" in shown.stdout
    assert "WORSE than straight cables" in run("show", "sag").stdout

    compared = run("compare", "sag", "1,2")
    assert compared.exit_code == 0, compared.output
    rows = [line for line in compared.stdout.splitlines() if "catenary/" in line]
    # Each physics has its own best: both versions are starred (one per physics).
    assert len(rows) == 2 and all(row.startswith("* ") for row in rows)
    assert "WORSE" in next(row for row in rows if "/lp/" in row)

    refused = run("alias", "sag", "production", "2")
    assert refused.exit_code == 1
    assert "worse than straight cables" in refused.stderr and "--force" in refused.stderr
    forced = run("alias", "sag", "production", "2", "--force")
    assert forced.exit_code == 0, forced.output
    assert "forced: worse_than_straight" in forced.stdout
    assert "production forced to version 2" in run("show", "sag").stdout
    moved = run("alias", "sag", "staging", "1")
    assert moved.exit_code == 0 and "sag@staging → version 1" in moved.stdout

    exported = tmp_path / "sag-v1.json"
    result = run("export", "sag", "1", "-o", str(exported))
    assert result.exit_code == 0, result.output
    assert json.loads(exported.read_text())["physics"]["tension_method"] == "min_norm"
    # `ik --surrogate` of the file solves with its physics (min_norm), not the defaults (lp).
    solved = runner.invoke(app, ["ik", "1,1,1", "--surrogate", str(exported), "--json"])
    assert solved.exit_code == 0, solved.output
    assert json.loads(solved.stdout)["tension_method"] == "min_norm"
    assert "does not say which physics" not in solved.stderr

    fis = tmp_path / "sag-v1-fis.zip"
    assert run("export", "sag", "1", "--fis", "-o", str(fis)).exit_code == 0
    imported = run("import", "sag", str(fis), "--robot", "paper")
    assert imported.exit_code == 0, imported.output
    assert imported.stdout.startswith("sag/3 · imported") and "positioning error" in imported.stdout
    assert run("show", "nothing").exit_code == 1
