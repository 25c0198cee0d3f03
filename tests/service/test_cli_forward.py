"""`cdpr-sag fk`: forward kinematics in this process, the inverse of `ik --statics coupled`,
from the command line or a CSV, as a table, JSON or CSV."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from cdpr import presets
from cdpr.forward import forward_kinematics
from cdpr.statics import inverse_kinematics
from service.cli import app

runner = CliRunner()
POSES = np.array([[1.0, 1.0, 1.0], [-2.0, 0.5, 2.0]])


def _lengths() -> np.ndarray:
    return inverse_kinematics(presets.paper(), POSES, statics="coupled").cable_length.tolist()


def test_fk_inverts_coupled_ik_and_equals_the_core() -> None:
    lengths = _lengths()
    args = ["fk", *(",".join(repr(v) for v in row) for row in lengths), "--json"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    columns = json.loads(result.output)
    assert columns["status"] == ["ok", "ok"]
    assert_allclose(columns["poses"], POSES, rtol=0, atol=1e-9)
    core = forward_kinematics(presets.paper(), np.array(lengths))
    assert_allclose(columns["tension_effector"], core.tension_effector, rtol=0, atol=0)
    table = runner.invoke(app, ["fk", ",".join(map(repr, lengths[0])), "1,1,1,1"])
    assert "P = (1.0000, 1.0000, 1.0000) m" in table.output
    assert "set 1: unreachable" in table.output
    assert "<bool>" not in runner.invoke(app, ["fk", "--help"]).output


def test_fk_csv_in_and_out_and_bad_input(tmp_path: Path) -> None:
    source = tmp_path / "lengths.csv"
    source.write_text(
        "L1,L2,L3,L4\n" + "\n".join(",".join(map(repr, row)) for row in _lengths()) + "\n"
    )
    out = tmp_path / "fk.csv"
    result = runner.invoke(app, ["fk", "--input", str(source), "--output", str(out)])
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(out.open()))
    got = np.array([[float(row[axis]) for axis in "xyz"] for row in rows])
    assert_allclose(got, POSES, rtol=0, atol=1e-9)
    assert [row["within_limits"] for row in rows] == ["true", "true"]
    wrong = runner.invoke(app, ["fk", "6,6,6"])
    assert wrong.exit_code == 2 and "4 cables" in wrong.output
    bad = runner.invoke(app, ["fk", "6,six,6,6"])
    assert bad.exit_code == 2 and "set 0" in bad.output


def test_fk_of_lengths_in_mm_and_too_short_says_why_and_never_a_traceback() -> None:
    # Lengths typed in mm: the effector settles far below the floor with tensions beyond the
    # limits; the table ends with the hints and the limits' note, not a formatting error.
    mm = runner.invoke(app, ["fk", "6000,6000,6000,6000", "--robot", "paper"])
    assert mm.exit_code == 0, mm.output
    assert "are they in mm?" in mm.output and "below the floor" in mm.output
    assert "tensions OUTSIDE the limits (80 to 3000 N)" in mm.output
    short = runner.invoke(app, ["fk", "5.5,5.5,5.5,5.5", "--robot", "paper"])
    assert short.exit_code == 0, short.output
    assert "set 0: unreachable (lengths_cannot_reach)" in short.output
    assert "cannot reach" in short.output
