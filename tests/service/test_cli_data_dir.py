"""`cdpr-sag keys list/revoke` where there is no data directory: a message, no stray database."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdpr_cli import app


def test_keys_list_elsewhere_says_where_it_looked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    unset = {k: None for k in os.environ if k.startswith("CDPR_")}
    for command in (["keys", "list"], ["keys", "revoke", "some-key"]):
        ran = CliRunner().invoke(app, command, env=unset)
        assert ran.exit_code == 1, ran.output
        assert ran.exception is None or isinstance(ran.exception, SystemExit)
        assert f"no database at {tmp_path.resolve() / 'var' / 'cdpr.sqlite3'}" in ran.output
        assert "CDPR_DATA_DIR" in ran.output
    assert not (tmp_path / "var").exists()
