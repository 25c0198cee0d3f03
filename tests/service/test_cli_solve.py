"""`cdpr-sag ik` as a user types it: negative coordinates without `--`, plain help, CSV in and
out, a surrogate file, and the effector tensions under the limit marked in the table."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from cdpr import presets
from cdpr.anfis import ANFIS
from cdpr.statics import inverse_kinematics
from cdpr.surrogate import predict_sag
from cdpr.workspace import sample_workspace
from cdpr_cli import app

runner = CliRunner()


def test_negative_coordinates_need_no_double_dash() -> None:
    result = runner.invoke(app, ["ik", "-1,0,1", "2.8,-0.5,1.2", "--json"])
    assert result.exit_code == 0, result.output
    columns = json.loads(result.output)
    expected = inverse_kinematics(presets.paper(), np.array([[-1, 0, 1], [2.8, -0.5, 1.2]]))
    assert_allclose(columns["cable_length"], expected.cable_length, rtol=0, atol=0)
    assert columns["tensions_within_limits"] == [True, False]
    bogus = runner.invoke(app, ["ik", "0,0,1", "--bogus"])
    assert bogus.exit_code == 2 and "no such option: --bogus" in bogus.output


@pytest.mark.parametrize(
    "command",
    [["--help"], ["ik", "--help"], ["train", "--help"], ["jobs", "--help"], ["dataset", "--help"]],
)
def test_help_shows_no_metavar_on_flags(command: list[str]) -> None:
    result = runner.invoke(app, command)
    assert result.exit_code == 0, result.output
    assert "<bool>" not in result.output


def test_the_table_marks_effector_tensions_under_the_lower_limit() -> None:
    result = runner.invoke(app, ["ik", "2.8,-0.5,1.2"])
    assert result.exit_code == 0, result.output
    marked = [line for line in result.output.splitlines() if line.rstrip().endswith("*")]
    assert len(marked) == 1 and "77.3" in marked[0]
    assert "effector tension under the lower limit (80 N)" in result.output
    coupled = runner.invoke(app, ["ik", "2.8,-0.5,1.2", "--statics", "coupled"])
    assert "*" not in coupled.output


def test_csv_in_and_out(tmp_path: Path) -> None:
    poses = tmp_path / "poses.csv"
    poses.write_text("name,x,y,z\na,0,0,1\nb,-2.8,0,1\nc,3.9,3.9,0.05\n")
    out = tmp_path / "out.csv"
    result = runner.invoke(
        app, ["ik", "--input", str(poses), "--output", str(out), "--tension-method", "min_norm"]
    )
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(out.open()))
    assert [row["status"] for row in rows] == ["ok", "ok", "infeasible"]
    expected = inverse_kinematics(
        presets.paper(), np.array([[0, 0, 1], [-2.8, 0, 1]]), tension_method="min_norm"
    )
    got = np.array([[float(row[f"cable_length_{c}"]) for c in range(1, 5)] for row in rows[:2]])
    assert_allclose(got, expected.cable_length, rtol=0, atol=0)  # repr: exact round trip
    assert rows[2]["cable_length_1"] == "" and rows[2]["tensions_within_limits"] == ""
    stdout = runner.invoke(app, ["ik", "0,0,1", "--output", "-"])
    assert stdout.output.splitlines()[0].startswith("x,y,z,status")
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z\n0,0,1\n0,zero,1\n")
    failed = runner.invoke(app, ["ik", "--input", str(bad)])
    assert failed.exit_code == 2 and "line 3" in failed.output


def test_a_surrogate_file_predicts_the_sag(tmp_path: Path) -> None:
    robot = presets.paper()
    data = sample_workspace(robot, 300, sampling="sobol", seed=3)
    model = ANFIS(mfs_per_input=2, epochs=2).fit(data.points, data.ik.sag_length)
    path = tmp_path / "model.json"
    path.write_text(json.dumps(model.to_dict()))
    result = runner.invoke(app, ["ik", "0,0,1", "1,1,1", "--surrogate", str(path), "--json"])
    assert result.exit_code == 0, result.output
    columns = json.loads(result.stdout)
    exact = inverse_kinematics(robot, np.array([[0, 0, 1], [1, 1, 1]]))
    expected = predict_sag(model, exact, robot=robot)
    assert_allclose(columns["sag_predicted"], expected.sag, rtol=0, atol=0)
    assert "does not say which physics" in result.stderr
    table = runner.invoke(app, ["ik", "0,0,1", "--surrogate", str(path)])
    assert "predicted sag [mm]" in table.stdout
    missing = runner.invoke(app, ["ik", "0,0,1", "--surrogate", "paper-sag@production"])
    assert missing.exit_code == 2 and "needs --url" in missing.output


def test_ik_here_says_why_a_pose_is_not_solved_and_hints_at_mm() -> None:
    from typer.testing import CliRunner

    from cdpr_cli import app

    done = CliRunner().invoke(app, ["ik", "0,0,8000", "1000,500,2000", "--robot", "paper"])
    assert done.exit_code == 0, done.output
    assert "pose 0 (0, 0, 8000) m: infeasible (outside_frame)" in done.output
    assert "are they in mm?" in done.output
