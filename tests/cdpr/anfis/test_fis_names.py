"""Exported .fis files name a sag surrogate's variables (x, y, z; sag_1, …) and their ranges
in metres, and read back exactly; files with the old names (input1…, output) still read."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr import presets
from cdpr.anfis import ANFIS, read_fis, write_fis
from cdpr.anfis.fis import from_fis_texts, to_fis_texts
from cdpr.workspace import sample_workspace

DATA = Path(__file__).with_name("data")


@pytest.fixture(scope="module")
def sag_model() -> tuple[ANFIS, np.ndarray]:
    data = sample_workspace(presets.paper(), 200, sampling="sobol", seed=4)
    model = ANFIS(mfs_per_input=2, epochs=2).fit(data.points, data.ik.sag_length)
    return model, data.points


def _field(text: str, section: str, key: str) -> str:
    block = text.split(f"[{section}]", 1)[1].split("\n\n", 1)[0]
    match = re.search(rf"^{key}=(.*)$", block, flags=re.M)
    assert match is not None, (section, key)
    return match.group(1)


def test_a_sag_surrogate_names_x_y_z_and_sag_per_cable(
    sag_model: tuple[ANFIS, np.ndarray], tmp_path: Path
) -> None:
    model, points = sag_model
    texts = to_fis_texts(model, name="paper")
    assert len(texts) == 4
    for cable, text in enumerate(texts, start=1):
        assert [_field(text, f"Input{j}", "Name") for j in (1, 2, 3)] == ["'x'", "'y'", "'z'"]
        assert _field(text, "Output1", "Name") == f"'sag_{cable}'"
        # Ranges in metres: the span of the training positions and of the cable's sag.
        low, high = (float(v) for v in _field(text, "Input3", "Range").strip("[]").split())
        assert (low, high) == (points[:, 2].min(), points[:, 2].max())
        out_low, out_high = (float(v) for v in _field(text, "Output1", "Range").strip("[]").split())
        assert 0 <= out_low < out_high < 0.1  # metres of sag, not millimetres
    back = read_fis(write_fis(model, tmp_path, name="paper"))
    assert_allclose(back.predict(points), model.predict(points), rtol=0, atol=0)


def test_names_can_be_given_and_are_checked(sag_model: tuple[ANFIS, np.ndarray]) -> None:
    model, _ = sag_model
    text = to_fis_texts(model, input_names=["px", "py", "pz"], output_names=["a", "b", "c", "d"])[1]
    assert _field(text, "Input1", "Name") == "'px'" and _field(text, "Output1", "Name") == "'b'"
    with pytest.raises(ValueError, match="names"):
        to_fis_texts(model, input_names=["x", "y"])
    with pytest.raises(ValueError, match="variable name"):
        to_fis_texts(model, output_names=["sag 1", "b", "c", "d"])


def test_files_with_the_old_names_still_read() -> None:
    old = [path.read_text() for path in sorted(DATA.glob("*.fis"))]
    assert any("Name='input1'" in text for text in old)
    for text in old:
        assert from_fis_texts([text]).n_features_in_ >= 1
