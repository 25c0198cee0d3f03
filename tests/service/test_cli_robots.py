"""`cdpr-sag robots …`, `jobs cancel`, and `ik`/`fk --robot NAME --url` against an in-process
app (the CLI's HTTP client is a TestClient of it): a user's own robot registered from a JSON
file, listed, shown, revised; errors as one clear message naming the field, never a
traceback."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from starlette.testclient import TestClient
from typer.testing import CliRunner

from cdpr_cli import app
from cdpr_cli import client as cli_client
from tests.service.conftest import Team

runner = CliRunner()
# The camera rig: 4 cables over a 20 m x 15 m field, anchors on 10 m masts.
CAMERA_RIG: dict[str, Any] = {
    "name": "camera-rig",
    "anchors": [[10, 7.5, 10], [-10, 7.5, 10], [-10, -7.5, 10], [10, -7.5, 10]],
    "cable": {"linear_density": 0.3, "axial_stiffness": 8e6},
    "tension_limits": [100, 5000],
    "end_effector_mass": 15,
    "workspace_box": {"min": [-6, -4.5, 7.5], "max": [6, 4.5, 9.5]},
}


@pytest.fixture
def on_app(client: TestClient, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every CLI request goes to ``client``'s app (no server process)."""

    def make(base_url: str, headers: dict[str, str]) -> Any:
        return contextlib.nullcontext(
            TestClient(
                client.app, base_url=base_url, headers=headers, raise_server_exceptions=False
            )
        )

    monkeypatch.setattr(cli_client, "http_client", make)


@pytest.fixture
def cli(on_app: None, team: Team) -> Callable[..., Any]:
    def run(*args: str, scope: str = "admin", input: str | None = None) -> Any:
        env = {"CDPR_TOKEN": team.tokens[scope], "CDPR_URL": "http://testserver"}
        result = runner.invoke(app, list(args), env=env, input=input)
        assert "Traceback" not in result.output
        assert result.exception is None or isinstance(result.exception, SystemExit), repr(
            result.exception
        )
        return result

    return run


@pytest.fixture
def rig_file(tmp_path: Path) -> Path:
    path = tmp_path / "robot.json"
    path.write_text(json.dumps(CAMERA_RIG))
    return path


def test_robots_create_list_show_and_revise(
    cli: Callable[..., Any], rig_file: Path, tmp_path: Path
) -> None:
    made = cli("robots", "create", "--file", str(rig_file))
    assert made.exit_code == 0, made.output
    assert made.stdout.strip() == "camera-rig@1"
    assert "robot camera-rig revision 1 registered" in made.stderr
    listed = cli("robots", "list")
    assert listed.exit_code == 0, listed.output
    assert "camera-rig" in listed.stdout and "4 cables" in listed.stdout
    assert "1 of 1 robot(s)" in listed.stderr
    shown = cli("robots", "show", "camera-rig")
    assert shown.exit_code == 0, shown.output
    assert "rho = 0.3 kg/m, EA = 8e+06 N" in shown.stdout
    assert "(-6, -4.5, 7.5) – (6, 4.5, 9.5) m" in shown.stdout
    assert "floor:           not set" in shown.stdout
    assert json.loads(cli("robots", "show", "camera-rig", "--json").stdout)["revision"] == 1
    # The same name again: its next revision; --quiet prints the id only.
    again = cli("robots", "create", "-f", str(rig_file), "-q")
    assert again.exit_code == 0, again.output
    revision = json.loads(cli("robots", "show", again.stdout.strip(), "--json").stdout)
    assert revision["name"] == "camera-rig" and revision["revision"] == 2
    preset = cli("robots", "create", "--preset", "paper", "--name", "my-paper")
    assert preset.exit_code == 0 and preset.stdout.strip() == "my-paper@1", preset.output
    assert "my-paper" in cli("robots", "list").stdout


def test_robots_create_takes_a_floor(cli: Callable[..., Any], rig_file: Path) -> None:
    made = cli("robots", "create", "--file", str(rig_file), "--floor", "-0.5")
    assert made.exit_code == 0, made.output
    shown = cli("robots", "show", "camera-rig")
    assert "floor:           z = -0.5 m" in shown.stdout
    assert json.loads(cli("robots", "show", "camera-rig", "--json").stdout)["floor"] == -0.5
    high = cli("robots", "create", "--file", str(rig_file), "--floor", "12")
    assert (
        high.exit_code == 1 and "  floor: " in high.stderr and "below every anchor" in high.stderr
    )
    preset = cli("robots", "create", "--preset", "paper", "--floor", "0")
    assert preset.exit_code == 2 and "--floor goes with --file" in preset.output


def test_robots_create_errors_name_the_field(
    cli: Callable[..., Any], rig_file: Path, tmp_path: Path
) -> None:
    bad = dict(CAMERA_RIG, cable={"linear_density": -0.3})
    rig_file.write_text(json.dumps(bad))
    refused = cli("robots", "create", "--file", str(rig_file))
    assert refused.exit_code == 1
    assert "HTTP 422" in refused.stderr
    assert "  cable.linear_density: " in refused.stderr
    not_json = tmp_path / "typo.json"
    not_json.write_text('{"name": "x",,}')
    unreadable = cli("robots", "create", "--file", str(not_json))
    assert unreadable.exit_code == 2 and "is not JSON" in unreadable.output
    listed = tmp_path / "list.json"
    listed.write_text("[1, 2]")
    assert "one JSON object" in cli("robots", "create", "--file", str(listed)).output
    missing = cli("robots", "create", "--file", str(tmp_path / "nope.json"))
    assert missing.exit_code == 2 and "cannot read" in missing.output
    assert cli("robots", "create").exit_code == 2  # neither --file nor --preset
    unknown = cli("robots", "show", "no-such-robot")
    assert unknown.exit_code == 1 and "HTTP 404" in unknown.stderr
    read_only = cli("robots", "create", "--preset", "paper", scope="read")
    assert read_only.exit_code == 1 and "HTTP 403" in read_only.stderr


def test_robots_archive_sends_delete_and_prints_the_answer(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The archive command's request and output, on a transport that answers as the API's
    contract says (DELETE /robots/{robot}); the route itself is tested with the API."""
    seen: list[tuple[str, str]] = []

    def answer(request: httpx.Request) -> httpx.Response:
        seen.append((request.method, request.url.path))
        if request.url.path.endswith("/missing"):
            return httpx.Response(
                404,
                json={"title": "Not found", "detail": "no robot 'missing'", "status": 404},
                headers={"content-type": "application/problem+json"},
            )
        return httpx.Response(200, json={"name": "camera-rig", "revision": 2})

    def make(base_url: str, headers: dict[str, str]) -> httpx.Client:
        return httpx.Client(
            base_url=base_url, headers=headers, transport=httpx.MockTransport(answer)
        )

    monkeypatch.setattr(cli_client, "http_client", make)
    done = runner.invoke(app, ["robots", "archive", "camera-rig", "--yes"])
    assert done.exit_code == 0, done.output
    assert seen == [("DELETE", "/api/v1/robots/camera-rig")]
    assert "archived robot camera-rig" in done.stdout
    assert "refused (409)" in done.stderr and "stay listed" in done.stderr
    declined = runner.invoke(app, ["robots", "archive", "camera-rig"], input="n\n")
    assert declined.exit_code == 1 and len(seen) == 1  # asked, refused: nothing sent
    missing = runner.invoke(app, ["robots", "archive", "missing", "-y"])
    assert missing.exit_code == 1 and "HTTP 404 Not found: no robot 'missing'" in missing.stderr


def test_jobs_cancel(cli: Callable[..., Any], client: TestClient, team: Team) -> None:
    assert cli("robots", "create", "--preset", "paper", "--name", "rig").exit_code == 0
    # `dataset --robot NAME` (the positional ROBOT still works); its job stays queued here.
    made = cli("dataset", "--robot", "rig", "--n-train", "20", "--n-check", "5", "-q")
    assert made.exit_code == 0, made.output
    dataset = client.get(f"/api/v1/datasets/{made.stdout.strip()}", headers=team.headers())
    assert dataset.json()["robot_name"] == "rig"
    job_id = dataset.json()["job_id"]
    cancelled = cli("jobs", "cancel", job_id)
    assert cancelled.exit_code == 0, cancelled.output
    assert f"{job_id} · dataset · cancelled" in cancelled.stdout
    again = cli("jobs", "cancel", job_id)
    assert again.exit_code == 1 and "HTTP 409" in again.stderr
    # `jobs` and `jobs ID` read as before.
    assert "cancelled" in cli("jobs", job_id).stdout
    assert job_id in cli("jobs", "--kind", "dataset").stdout


def test_ik_and_fk_name_a_service_robot(
    cli: Callable[..., Any], rig_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli("robots", "create", "--file", str(rig_file)).exit_code == 0
    solved = cli("ik", "0,0,8", "--robot", "camera-rig", "--url", "http://testserver", "--json")
    assert solved.exit_code == 0, solved.output
    answer = json.loads(solved.stdout)
    assert answer["status"] == ["ok"]
    lengths = answer["cable_length"][0]
    assert len(lengths) == 4 and all(12 < length < 13.5 for length in lengths)
    table = cli("ik", "0,0,8", "--robot", "camera-rig", "--url", "http://testserver")
    assert "robot camera-rig (revision 1)" in table.stdout
    # The lengths back through forward kinematics on the service: near the pose.
    back = cli(
        "fk", ",".join(map(repr, lengths)), "--robot", "camera-rig", "--url", "http://testserver"
    )
    assert back.exit_code == 0, back.output
    assert "robot camera-rig (revision 1)" in back.stdout and "set 0: ok" in back.stdout
    # Here (no --url) the name is a preset's, and the message says what a service robot needs.
    local = cli("ik", "0,0,8", "--robot", "camera-rig")
    assert local.exit_code == 2 and "needs --url" in local.output
    # A file here, and the deprecated --preset still works.
    # (with the statics the service chose for the rig: its revision's default)
    here = cli("ik", "0,0,8", "--robot", str(rig_file), "--statics", answer["statics"], "--json")
    assert json.loads(here.stdout)["cable_length"][0] == pytest.approx(lengths, rel=1e-9)
    old = cli("ik", "0,0,1", "--preset", "paper")
    assert old.exit_code == 0 and "--preset is deprecated" in old.stderr
    assert cli("fk", "6.4,6.4,6.4,6.4", "--preset", "paper").exit_code == 0


def test_a_client_command_without_a_service_is_one_line() -> None:
    result = runner.invoke(
        app, ["robots", "list"], env={"CDPR_URL": "http://127.0.0.1:9", "CDPR_TOKEN": "x"}
    )
    assert result.exit_code == 3
    assert "cannot reach the service" in result.stderr and "Traceback" not in result.output


@pytest.fixture(autouse=True)
def _no_stray_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    # The commands run in a scratch directory: none of them writes a database there.
    monkeypatch.chdir(tmp_path)
    yield
    assert not (tmp_path / "var").exists()
