"""Round trips: to_dict/from_dict through JSON, MATLAB .fis files written and read back, and
hand-written .fis files in MATLAB's layout evaluated against the formula by hand."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cdpr.anfis import ANFIS, read_fis, write_fis
from cdpr.anfis.datasets import three_input
from cdpr.anfis.fis import from_fis_texts

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module", params=["gbell", "gauss", "gauss2"])
def fitted(request: pytest.FixtureRequest) -> tuple[ANFIS, np.ndarray]:
    X, y, Xc, yc = three_input()
    Y = np.column_stack([y, np.log(y)])
    model = ANFIS(mfs_per_input=[2, 3, 2], mf_type=request.param, epochs=5).fit(
        X, Y, X_check=Xc, y_check=np.column_stack([yc, np.log(yc)])
    )
    return model, Xc


def test_dict_round_trip_through_json_is_exact(fitted: tuple[ANFIS, np.ndarray]) -> None:
    model, Xc = fitted
    text = json.dumps(model.to_dict())
    again = ANFIS.from_dict(json.loads(text))
    np.testing.assert_array_equal(again.predict(Xc), model.predict(Xc))
    assert json.dumps(again.to_dict()) == text
    assert again.get_params() == model.get_params()
    np.testing.assert_array_equal(again.history_.train_rmse, model.history_.train_rmse)


def test_from_dict_rejects_other_formats_and_broken_shapes(
    fitted: tuple[ANFIS, np.ndarray],
) -> None:
    model, _ = fitted
    data = model.to_dict()
    with pytest.raises(ValueError, match=r"`format` must be 'cdpr\.anfis/1'"):
        ANFIS.from_dict({**data, "format": "other"})
    broken = json.loads(json.dumps(data))
    broken["consequents"][0] = broken["consequents"][0][:-1]
    with pytest.raises(ValueError):
        ANFIS.from_dict(broken)


def test_fis_files_round_trip_per_output(fitted: tuple[ANFIS, np.ndarray], tmp_path: Path) -> None:
    model, Xc = fitted
    paths = write_fis(model, tmp_path, name="sag")
    assert [p.name for p in paths] == ["sag_out1.fis", "sag_out2.fis"]
    text = paths[0].read_text()
    assert "Type='sugeno'" in text and "NumRules=12" in text and "[Rules]" in text
    again = read_fis(paths)
    np.testing.assert_array_equal(again.predict(Xc), model.predict(Xc))
    single = read_fis(paths[1])
    np.testing.assert_array_equal(single.predict(Xc), model.predict(Xc)[:, 1])


def _gauss(x: np.ndarray, sigma: float, c: float) -> np.ndarray:
    return np.exp(-((x - c) ** 2) / (2 * sigma**2))


def test_hand_written_partial_rule_base_evaluates_by_hand() -> None:
    model = read_fis(DATA / "gauss_partial.fis")
    rng = np.random.default_rng(1)
    X = np.column_stack([rng.uniform(-5, 5, 50), rng.uniform(0, 10, 50)])
    x, y = X[:, 0], X[:, 1]
    w1 = _gauss(x, 1.0, -1.0) * _gauss(y, 2.0, 1.0)  # rule 1: low, near -> x + 2 y + 3
    w2 = _gauss(x, 1.5, 2.0) * _gauss(y, 3.0, 8.0)  # rule 2: high, far -> -x + 0.5 y
    w3 = _gauss(x, 1.0, -1.0) * _gauss(y, 3.0, 8.0)  # rule 3: low, far -> 4
    expected = (w1 * (x + 2 * y + 3) + w2 * (-x + 0.5 * y) + w3 * 4.0) / (w1 + w2 + w3)
    np.testing.assert_allclose(model.predict(X), expected, rtol=1e-12, atol=1e-12)
    assert model.n_rules_ == 3 and model.mf_type == "gauss"


def test_hand_written_gbell_grid_evaluates_by_hand() -> None:
    model = read_fis(DATA / "gbell_grid.fis")
    X = np.array([[0.0, 0.0], [0.3, 0.8], [1.0, 0.5], [0.6, 0.1]])
    x, y = X[:, 0], X[:, 1]

    def bell(v: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
        return 1.0 / (1.0 + np.abs((v - c) / a) ** (2 * b))

    a1, a2 = bell(x, 0.5, 2, 0), bell(x, 0.5, 2, 1)
    b1, b2 = bell(y, 0.25, 1.5, 0), bell(y, 0.25, 1.5, 1)
    w = [a1 * b1, a1 * b2, a2 * b1, a2 * b2]
    f = [np.ones_like(x), x, y, x + y - 1]
    expected = sum(wi * fi for wi, fi in zip(w, f, strict=True)) / sum(w)
    np.testing.assert_allclose(model.predict(X), expected, rtol=1e-12, atol=1e-15)
    # written again in our layout and read back: identical
    again = from_fis_texts(model.to_fis(), single_output=True)
    np.testing.assert_array_equal(again.predict(X), model.predict(X))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("Type='sugeno'", "Type='mamdani'"), "`Type` must be 'sugeno'"),
        (("DefuzzMethod='wtaver'", "DefuzzMethod='wtsum'"), "`DefuzzMethod` must be 'wtaver'"),
        (("'gbellmf',[0.5 2 0]", "'trimf',[0 0.5 1]"), "input MF type must be one of"),
        (("1 1, 1 (1) : 1", "1 1, 1 (0.5) : 1"), "only weight 1 and AND"),
        (("1 1, 1 (1) : 1", "0 1, 1 (1) : 1"), "must name one MF"),
        (("'linear',[0 0 1]", "'linear',[0 1]"), "output MFs must be linear"),
    ],
)
def test_unsupported_fis_content_is_a_clear_error(change: tuple[str, str], message: str) -> None:
    text = (DATA / "gbell_grid.fis").read_text()
    assert change[0] in text
    with pytest.raises(ValueError, match=message):
        from_fis_texts([text.replace(*change, 1)])


def test_numpy_scalar_hyper_parameters_serialise() -> None:
    X, y, _, _ = three_input()
    model = ANFIS(
        mfs_per_input=np.int64(2), epochs=np.int64(2), initial_step_size=np.float64(0.05)
    ).fit(X, y)
    data = json.loads(json.dumps(model.to_dict()))
    assert data["hyper_parameters"]["epochs"] == 2
    assert data["hyper_parameters"]["mfs_per_input"] == 2
    np.testing.assert_array_equal(ANFIS.from_dict(data).predict(X), model.predict(X))
