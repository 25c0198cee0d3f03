"""`cdpr-sag trajectories evaluate` against an in-process app: the closed curve inside the
robot's own workspace box (not the seed's z = 1 m), waypoints from a CSV file, the positioning
error, the nodes as CSV and the plot as PNG."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from cdpr_cli.trajectories import closed_curve_in
from tests.service.test_cli_robots import CAMERA_RIG, cli, on_app  # noqa: F401 (fixtures)


@pytest.fixture
def rig(cli: Callable[..., Any], tmp_path: Path) -> str:  # noqa: F811
    path = tmp_path / "robot.json"
    path.write_text(json.dumps(CAMERA_RIG))
    assert cli("robots", "create", "--file", str(path)).exit_code == 0
    return "camera-rig"


def test_the_closed_curve_follows_the_robots_box() -> None:
    assert closed_curve_in(None) == ([0.0, 0.0, 1.0], [2.8, 1.5])
    paper_box = {"min": [-3.5, -3.5, 0.2], "max": [3.5, 3.5, 3.0]}
    assert closed_curve_in(paper_box) == ([0.0, 0.0, 1.0], [2.8, 1.5])
    center, radii = closed_curve_in(CAMERA_RIG["workspace_box"])
    assert center == [0.0, 0.0, 8.5] and radii == pytest.approx([4.2, 3.15])


def test_closed_curve_with_positioning_error_to_csv_and_png(
    cli: Callable[..., Any],  # noqa: F811
    rig: str,
    tmp_path: Path,
) -> None:
    out = tmp_path / "results.csv"
    done = cli(
        "trajectories", "evaluate", "--robot", rig, "--closed-curve", "--nodes", "24",
        "--position-error", "--output", str(out),
    )  # fmt: skip
    assert done.exit_code == 0, done.output
    # The rig's cables weigh as much as its camera: its physics report makes `coupled` its
    # default statics, which the evaluation follows when no --statics is given.
    assert "24 nodes (ellipse), catenary cables, lp tensions, coupled statics" in done.stdout
    assert "not solved" not in done.stdout  # inside the rig's box: every node solves
    assert "positioning error of straight: max" in done.stdout
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert len(rows) == 24
    assert {row["status"] for row in rows} == {"ok"}
    assert all(float(row["z"]) == 8.5 for row in rows)
    # Metres, one column per model: cm-scale for this rig's heavy, elastic cables.
    assert 1e-3 < float(rows[0]["position_error_straight"]) < 1.0
    assert 1e-3 < float(rows[0]["position_error_decoupled"]) < 1.0
    assert "sag_length_4" in rows[0]
    plot = tmp_path / "plot.png"
    drawn = cli(
        "trajectories", "evaluate", "--robot", rig, "--closed-curve", "--nodes", "24",
        "--position-error", "--statics", "coupled", "-o", str(plot),
    )  # fmt: skip
    assert drawn.exit_code == 0, drawn.output
    assert "coupled statics" in drawn.stdout and "position_error plot" in drawn.stderr
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_waypoints_from_a_file(cli: Callable[..., Any], rig: str, tmp_path: Path) -> None:  # noqa: F811
    points = tmp_path / "waypoints.csv"
    points.write_text("x,y,z\n-4,-3,8\n4,-3,8\n4,3,9\n")
    out = tmp_path / "nodes.csv"
    done = cli(
        "trajectories", "evaluate", "--robot", rig, "--waypoints", str(points),
        "--nodes-per-segment", "5", "-o", str(out),
    )  # fmt: skip
    assert done.exit_code == 0, done.output
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert len(rows) == 11  # 2 segments of 5 pieces: 11 nodes
    assert [float(rows[-1][axis]) for axis in "xyz"] == [4.0, 3.0, 9.0]
    to_stdout = cli(
        "trajectories", "evaluate", "--robot", rig, "--waypoints", str(points), "--step", "2",
        "-o", "-",
    )  # fmt: skip
    assert to_stdout.exit_code == 0 and to_stdout.stdout.startswith("node,x,y,z,status")
    assert "nodes (waypoints)" in to_stdout.stderr


def test_bad_requests_are_one_clear_message(
    cli: Callable[..., Any],  # noqa: F811
    rig: str,
    tmp_path: Path,
) -> None:
    assert "--robot NAME" in cli("trajectories", "evaluate", "--closed-curve").output
    both = cli("trajectories", "evaluate", "--robot", rig)
    assert both.exit_code == 2 and "--closed-curve or --waypoints" in both.output
    one = tmp_path / "one.csv"
    one.write_text("0,0,8\n")
    short = cli("trajectories", "evaluate", "--robot", rig, "--waypoints", str(one))
    assert short.exit_code == 2 and "a path needs 2 or more" in short.output
    refused = cli(
        "trajectories", "evaluate", "--robot", rig, "--closed-curve", "--radii", "-1,2",
    )  # fmt: skip
    assert refused.exit_code == 1 and "  path.ellipse.radii[0]: " in refused.stderr
    unknown = cli("trajectories", "evaluate", "--robot", "nope", "--closed-curve")
    assert unknown.exit_code == 1 and "HTTP 404" in unknown.stderr
    no_model = cli(
        "trajectories", "evaluate", "--robot", rig, "--closed-curve", "--surrogate", "none@x",
    )  # fmt: skip
    assert no_model.exit_code == 1 and "HTTP 404" in no_model.stderr
