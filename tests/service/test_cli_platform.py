"""The CLI with a rigid platform: `robots create` with `--platform`, `ik` and `fk` on
6-number poses here (`--robot cogiro`) and on a service, orientation in the output."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.testing import assert_allclose

from cdpr import presets
from cdpr.statics import inverse_kinematics
from cdpr_cli import app
from tests.service.test_cli_robots import cli, on_app, runner  # noqa: F401 (fixtures)
from tests.service.test_platform_http import _box8

POSES = ["0,0,2", "1,-0.5,2.5,0.05,-0.03,0.2"]
SIX = np.array([[0, 0, 2, 0, 0, 0], [1, -0.5, 2.5, 0.05, -0.03, 0.2]], dtype=float)


def _json(result: Any) -> dict[str, Any]:
    assert result.exit_code == 0, result.output
    return dict(json.loads(result.stdout))


def test_ik_here_takes_6_number_poses_and_fk_recovers_them() -> None:
    answer = _json(
        runner.invoke(app, ["ik", *POSES, "--robot", "cogiro", "--statics", "coupled", "--json"])
    )
    expected = inverse_kinematics(presets.get("cogiro"), SIX, statics="coupled")
    assert answer["status"] == ["ok", "ok"]
    assert_allclose(answer["poses"], SIX, rtol=0, atol=0)
    assert_allclose(answer["cable_length"], expected.cable_length, rtol=1e-12, atol=1e-12)
    assert max(answer["residual_moment"]) < 1e-6
    table = runner.invoke(app, ["ik", *POSES, "--robot", "cogiro", "--statics", "coupled"])
    assert "pose 1 (1, -0.5, 2.5) m (0.05, -0.03, 0.2) rad: ok" in table.stdout
    lengths = ",".join(repr(v) for v in answer["cable_length"][1])
    back = runner.invoke(app, ["fk", lengths, "--robot", "cogiro"])
    assert back.exit_code == 0, back.output
    assert "(roll, pitch, yaw) = (0.05000, -0.03000, 0.20000) rad" in back.stdout
    as_json = _json(runner.invoke(app, ["fk", lengths, "--robot", "cogiro", "--json"]))
    assert_allclose(as_json["poses"][0], SIX[1], rtol=0, atol=1e-8)


def test_pose_sizes_are_refused_with_a_message() -> None:
    four = runner.invoke(app, ["ik", "0,0,1,0", "--robot", "cogiro"])
    assert four.exit_code == 2 and "x,y,z,roll,pitch,yaw" in four.output
    point_mass = runner.invoke(app, ["ik", "0,0,1,0,0,0.1", "--robot", "paper"])
    assert point_mass.exit_code == 2 and "platform" in point_mass.output


def test_ik_csv_of_platform_poses(tmp_path: Path) -> None:
    source = tmp_path / "poses.csv"
    source.write_text("x,y,z,roll,pitch,yaw\n0,0,2,0,0,0\n1,-0.5,2.5,0.05,-0.03,0.2\n")
    target = tmp_path / "out.csv"
    done = runner.invoke(app, ["ik", "-i", str(source), "--robot", "cogiro", "-o", str(target)])
    assert done.exit_code == 0, done.output
    header, *rows = [line.split(",") for line in target.read_text().splitlines()]
    assert header[:8] == ["x", "y", "z", "roll", "pitch", "yaw", "status", "residual_force"]
    assert header[8] == "residual_moment"
    assert_allclose([[float(v) for v in row[:6]] for row in rows], SIX, rtol=0, atol=1e-15)


def test_robots_create_with_a_platform_file_then_ik_fk_on_the_service(
    cli: Callable[..., Any],  # noqa: F811
    tmp_path: Path,
) -> None:
    body = _box8()
    platform = body.pop("platform")
    robot_file, platform_file = tmp_path / "box8.json", tmp_path / "platform.json"
    robot_file.write_text(json.dumps(body))
    platform_file.write_text(json.dumps(platform))
    made = cli("robots", "create", "--file", str(robot_file), "--platform", str(platform_file))
    assert made.exit_code == 0, made.output
    assert made.stdout.strip() == "box8@1"
    shown = cli("robots", "show", "box8")
    assert "platform:        rigid" in shown.stdout and "attachments" in shown.stdout
    assert "platform" in cli("robots", "list").stdout
    url = ("--url", "http://testserver")
    pose = "0.5,-0.3,2,0.05,-0.05,0.1"
    solved = _json(cli("ik", pose, "--robot", "box8", "--statics", "coupled", "--json", *url))
    assert_allclose(solved["poses"], [[0.5, -0.3, 2, 0.05, -0.05, 0.1]], rtol=0, atol=0)
    table = cli("ik", pose, "--robot", "box8", *url)
    assert "(0.05, -0.05, 0.1) rad: ok" in table.stdout
    wrong = cli("robots", "create", "--preset", "paper", "--platform", str(platform_file))
    assert wrong.exit_code == 2 and "--platform goes with --file" in wrong.output
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"attachments": platform["attachments"][:6]}))
    refused = cli("robots", "create", "--file", str(robot_file), "--platform", str(bad))
    assert refused.exit_code != 0 and "platform.attachments" in refused.output


def test_fk_on_the_service_prints_the_orientation(
    cli: Callable[..., Any],  # noqa: F811
) -> None:
    assert cli("robots", "create", "--preset", "cogiro").exit_code == 0
    url = ("--url", "http://testserver")
    answer = _json(cli("ik", POSES[1], "--robot", "cogiro", "--statics", "coupled", "--json", *url))
    lengths = ",".join(repr(v) for v in answer["cable_length"][0])
    back = cli("fk", lengths, "--robot", "cogiro", *url)
    assert back.exit_code == 0, back.output
    assert "(roll, pitch, yaw) = (0.05000, -0.03000, 0.20000) rad" in back.stdout
