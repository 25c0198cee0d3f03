"""`cdpr-sag trajectories evaluate --waypoints` with a platform robot's 6-number waypoints
(x, y, z, roll, pitch, yaw): the nodes' CSV carries the orientation and its error; mixed or
other counts are refused before any request."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import typer
from starlette.testclient import TestClient

from cdpr_cli.trajectories import read_waypoints_csv
from tests.service.conftest import Team
from tests.service.test_cli_robots import cli, on_app  # noqa: F401 (fixtures)


def test_six_number_waypoints(
    cli: Callable[..., Any],  # noqa: F811
    client: TestClient,
    team: Team,
    tmp_path: Path,
) -> None:
    # The preset route registers the platform robot (no CLI command registers presets).
    client.post("/api/v1/robots/presets/cogiro", headers=team.headers("write"))
    points = tmp_path / "waypoints.csv"
    points.write_text("x,y,z,roll,pitch,yaw\n-1,-0.5,1.5,0,0,0\n1,0.5,2,0.04,0,0.1\n")
    out = tmp_path / "nodes.csv"
    done = cli(
        "trajectories", "evaluate", "--robot", "cogiro", "--waypoints", str(points),
        "--nodes-per-segment", "4", "--position-error", "-o", str(out),
    )  # fmt: skip
    assert done.exit_code == 0, done.output
    assert "orientation max" in done.stdout
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert len(rows) == 5 and float(rows[-1]["yaw"]) == 0.1 and float(rows[2]["yaw"]) > 0
    assert float(rows[-1]["orientation_error_straight"]) > 0


def test_waypoint_files(tmp_path: Path) -> None:
    bare = tmp_path / "bare.csv"
    bare.write_text("0,0,1,0.1,0,0\n1,0,1,0,0,0.2\n")
    assert read_waypoints_csv(bare) == [[0, 0, 1, 0.1, 0, 0], [1, 0, 1, 0, 0, 0.2]]
    positions = tmp_path / "positions.csv"
    positions.write_text("z,y,x,note\n1,2,3,a\n4,5,6,b\n")
    assert read_waypoints_csv(positions) == [[3, 2, 1], [6, 5, 4]]
    for text in ("0,0,1,0.1,0,0\n1,0,1\n", "0,0,1,0\n"):
        bad = tmp_path / "bad.csv"
        bad.write_text(text)
        with pytest.raises(typer.BadParameter):
            read_waypoints_csv(bad)
