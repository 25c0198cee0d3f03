"""The `cdpr-sag` command: keys create, ik, and serve (API + worker, stopped by Ctrl-C)."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from cdpr import presets
from cdpr.statics import inverse_kinematics
from cdpr_cli import app
from service.db.engine import Database
from service.keys import service as keys_service

runner = CliRunner()
CLI = [sys.executable, "-m", "cdpr_cli"]


def test_keys_create_prints_a_working_token(
    database_url: str, database: Database, tmp_path: Path
) -> None:
    env = {"CDPR_DATABASE_URL": database_url, "CDPR_DATA_DIR": str(tmp_path)}
    result = runner.invoke(
        app, ["keys", "create", "--team", "cli-team", "--scope", "write"], env=env
    )
    assert result.exit_code == 0, result.output
    token = result.output.strip().splitlines()[-1]
    with database.read_session() as session:
        principal = keys_service.authenticate(session, token)
    assert principal is not None
    assert principal.team_name == "cli-team" and principal.scope == "write"
    bad = runner.invoke(app, ["keys", "create", "--scope", "root"], env=env)
    assert bad.exit_code != 0
    assert principal.key_id is not None
    listed = runner.invoke(app, ["keys", "list", "--team", "cli-team"], env=env)
    assert listed.exit_code == 0 and principal.key_id in listed.output
    assert token not in listed.output
    revoked = runner.invoke(app, ["keys", "revoke", principal.key_id], env=env)
    assert revoked.exit_code == 0, revoked.output
    with database.read_session() as session:
        assert keys_service.authenticate(session, token) is None
    assert runner.invoke(app, ["keys", "revoke", "no-such-key"], env=env).exit_code == 1
    assert runner.invoke(app, ["keys", "list", "--team", "no-such-team"], env=env).exit_code == 1


def test_ik_prints_the_core_answer() -> None:
    result = runner.invoke(app, ["ik", "0,0,1", "2.8,0,1", "--json"])
    assert result.exit_code == 0, result.output
    columns = json.loads(result.output)
    expected = inverse_kinematics(presets.paper(), np.array([[0, 0, 1], [2.8, 0, 1]]))
    assert columns["status"] == ["ok", "ok"]
    assert_allclose(columns["cable_length"], expected.cable_length, rtol=0, atol=0)
    table = runner.invoke(app, ["ik", "0,0,1", "--statics", "coupled"])
    assert table.exit_code == 0 and "pose 0 (0, 0, 1) m: ok" in table.output
    assert runner.invoke(app, ["ik", "0,0"]).exit_code != 0
    assert runner.invoke(app, ["ik", "0,0,1", "--tension-method", "simplex"]).exit_code == 2


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _group_alive(pgid: int) -> list[int]:
    alive = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                alive.append(int(entry.name))
    return alive


@pytest.mark.parametrize(
    ("api_processes", "stop"),
    [
        (1, "ctrl-c"),  # SIGINT to the process group, as a terminal does
        (2, "ctrl-c"),
        (1, "sigterm"),  # SIGTERM to serve alone, as `docker stop` and systemd do
    ],
)
def test_serve_runs_api_and_worker_and_stops_both(
    database_url: str, database: Database, tmp_path: Path, api_processes: int, stop: str
) -> None:
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("CDPR_")}
    env["CDPR_DATA_DIR"] = str(tmp_path / "var")
    embedded = database_url.startswith("sqlite")
    token = None
    if not embedded:  # scale-out mode: nothing is generated, the operator sets the token
        token = "cdpr_serve-test-token-0123456789abcdefgh"
        env.update(CDPR_DATABASE_URL=database_url, CDPR_BOOTSTRAP_TOKEN=token)
    process = subprocess.Popen(
        [*CLI, "serve", "--port", str(port), "--workers", str(api_processes)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    assert process.stdout is not None
    output: list[str] = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = process.stdout.readline()
            output.append(line)
            started = sum("Application startup complete" in seen for seen in output)
            if started >= api_processes or process.poll() is not None:
                break
        text = "".join(output)
        assert f"listening on http://127.0.0.1:{port}" in text, text
        if embedded:
            match = re.search(r"export CDPR_TOKEN=(\S+)", text)
            assert match, text
            token = match.group(1)
        headers = {"Authorization": f"Bearer {token}"}
        base = f"http://127.0.0.1:{port}"
        assert httpx.get(f"{base}/readyz", timeout=10).status_code == 200
        # The banner's curl line works as printed, with the token exported (issue 13: it
        # lacked the Content-Type and answered 415).
        # Every curl line works as printed, in order: under PostgreSQL the first registers
        # the `paper` robot, which serve makes only in the embedded mode (issue 24).
        curls = [line.strip() for line in text.splitlines() if line.strip().startswith("curl")]
        assert len(curls) == (1 if embedded else 2), text
        for curl in curls:
            ran = subprocess.run(
                ["bash", "-c", curl],
                env={**env, "CDPR_TOKEN": str(token)},
                capture_output=True,
                text=True,
                timeout=30,
                check=False,
            )
            assert ran.returncode == 0, ran.stderr
        assert json.loads(ran.stdout)["status"] == ["ok"], ran.stdout
        if not embedded:
            me = httpx.get(f"{base}/api/v1/me", headers=headers, timeout=10)
            assert me.json()["team"] == "default" and me.json()["scope"] == "admin"
        assert len(_group_alive(process.pid)) >= 1 + api_processes  # the API and the worker
    finally:
        if stop == "ctrl-c":
            os.killpg(process.pid, signal.SIGINT)
        else:
            process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            raise
    process.stdout.close()
    deadline = time.monotonic() + 10
    while _group_alive(process.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _group_alive(process.pid) == [], f"a process of serve outlived {stop}"
    assert process.returncode == 0


@pytest.mark.parametrize("command", [["--help"], ["serve", "--help"], ["keys", "--help"]])
def test_help(command: list[str]) -> None:
    assert runner.invoke(app, command).exit_code == 0
