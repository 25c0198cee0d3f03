"""The README's examples, run as written: its ```sh blocks with bash against a served instance
(`cdpr-sag serve` with its worker, as `make run` starts it), its ```python blocks in this
process. Only the service's address is replaced (the test server listens on a free port), so
the examples cannot drift from what the service does (issue 13: the training sequence failed
when pasted)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.e2e.harness import Stack

README = Path(__file__).resolve().parents[2] / "README.md"
README_URL = "http://127.0.0.1:8000"
# What the test itself is (`make test`) and what the harness does instead (`make run`).
NOT_RUN = ("make run", "make test")

pytestmark = pytest.mark.e2e
ON_SQLITE = pytest.mark.parametrize("stack_env", ["sqlite"], indirect=True)


def blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", README.read_text(), flags=re.M | re.S)


def documents(output: str) -> list[object]:
    """The JSON documents in ``output`` (curl prints answers without a final newline, so they
    run into each other and into the next line) and the other text, line by line."""
    decoder = json.JSONDecoder()
    found: list[object] = []
    index = 0
    while index < len(output):
        if output[index] == "{":
            document, index = decoder.raw_decode(output, index)
            found.append(document)
        else:
            stop = min(
                (k for k in (output.find("{", index), output.find("\n", index)) if k != -1),
                default=len(output),
            )
            text = output[index:stop].strip()
            if text:
                found.append(text)
            index = stop + (1 if stop < len(output) and output[stop] == "\n" else 0)
    return found


def test_the_readme_has_the_blocks_this_test_runs() -> None:
    shell = blocks("sh")
    skipped = [block for block in shell if block.lstrip().startswith(NOT_RUN)]
    assert len(skipped) == 1 and len(shell) >= 4
    assert len(blocks("python")) == 2


@ON_SQLITE
def test_the_readmes_shell_blocks_work_as_written(
    make_stack: Callable[..., Stack], tmp_path: Path
) -> None:
    if shutil.which("jq") is None:
        pytest.skip("jq is not installed (.ci/run installs it)")
    stack = make_stack(workers=0, with_worker=True)
    script = "\n".join(block for block in blocks("sh") if not block.lstrip().startswith(NOT_RUN))
    script = script.replace(README_URL, stack.base_url)
    env = {k: v for k, v in os.environ.items() if not k.startswith("CDPR_")}
    env.update(
        CDPR_TOKEN=stack.token,
        CDPR_URL=stack.base_url,
        PATH=f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}",
    )
    ran = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", script],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    output = ran.stdout
    assert ran.returncode == 0, f"{ran.stderr}\n{output}\n{stack.log_text()}"
    found = documents(output)
    answers = [item for item in found if isinstance(item, dict)]
    # The first call: the README's JSON, to rounding (the last digit of a length differs by one
    # ulp between CPUs and BLAS builds; the statuses are exact).
    first = answers[0]
    readme_answer = json.loads(
        re.sub(
            r'"…"',
            '"x"',
            re.findall(r"^```json\n(.*?)^```", README.read_text(), flags=re.M | re.S)[0],
        )
    )
    assert first["status"] == readme_answer["status"]
    for column in ("cable_length", "sag_length"):
        assert np.allclose(first[column], readme_answer[column], rtol=1e-12, atol=1e-15), column
    assert (tmp_path / "sag.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "training: succeeded" in output
    moved = next(item for item in answers if "alias" in item)
    assert {key: moved[key] for key in ("name", "alias", "version", "previous_version")} == {
        "name": "paper-sag",
        "alias": "production",
        "version": 1,
        "previous_version": None,
    }
    assert moved["forced"] is None  # the README's model passes the gate (no force needed)
    predicted = next(item for item in answers if "sag_predicted" in item)
    assert predicted["tension_method"] == "min_norm"  # the surrogate's physics
    assert all(value >= 0 for value in predicted["sag_predicted"][0])  # clipped, never < 0
    assert "paper-sag/2" in output
    assert "made paper-sag version 1" in output + ran.stderr
    assert "predicted sag [mm]" in output
    # Rigid platforms: the cogiro preset, its 6-number poses and moments, the CLI's orientation.
    assert next(item for item in answers if "platform" in item)["name"] == "cogiro"
    platform = next(item for item in answers if "residual_moment" in item)
    assert platform["status"] == ["ok", "ok"]
    assert platform["poses"] == [[0, 0, 2, 0, 0, 0], [1, -0.5, 2.5, 0.05, -0.03, 0.2]]
    assert max(platform["residual_moment"]) < 1e-6
    assert "(1, -0.5, 2.5) m (0.05, -0.03, 0.2) rad: ok" in output


def test_the_readmes_python_blocks_work_as_written() -> None:
    printed = io.StringIO()
    for block in blocks("python"):
        with contextlib.redirect_stdout(printed):
            exec(compile(block, "README.md", "exec"), {"__name__": "readme"})
    lines = printed.getvalue().splitlines()
    assert lines[0] == "['ok' 'ok']"
    max_error, rmse = (float(v) for v in lines[-1].split())
    # "about 0.9 mm and 0.25 mm"
    assert 0.5e-3 < max_error < 1.5e-3 and 0.1e-3 < rmse < 0.4e-3, lines[-1]
