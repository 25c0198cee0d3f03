"""Model files as a hostile client sends them (issue 15, items 3 and 4, and the `.fis` rule
index of item 9): every field of a `.fis` file is checked (422 naming the file and the line,
nothing stored), a model is held to the training limits at import and at every use, a stored
model that is broken or beyond the limits is a 4xx wherever it is used (never a 500 nor an
OOM), and the metrics of an import are computed in chunks of bounded size."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr.anfis import ANFIS
from cdpr.anfis.fis import from_fis_texts, to_fis_texts
from service.db.engine import Database
from service.db.tables import utc_now
from service.keys import repository as keys_repository
from service.models import evaluation, limits, surrogates
from service.models import repository as models_repository
from service.models.metrics import evaluate
from service.models.registry import Lineage, NewVersion, register_version
from service.models.schemas import MAX_MFS_PER_INPUT
from tests.service.conftest import Team, assert_problem
from tests.service.test_models import insert_dataset, sag_data

BOX = ([-3.5, -3.5, 0.2], [3.5, 3.5, 3.0])  # the paper robot's workspace box, m


def document(
    mfs: int = 2, n_outputs: int = 4, *, n_rules: int | None = None, mf_type: str = "gauss"
) -> dict[str, Any]:
    """The parameters of a small, sane model of the paper robot's sag (a grid of ``mfs``
    Gaussian functions per input over the workspace box; ``n_rules`` repeats the grid's rules
    to make more), as ``ANFIS.to_dict`` writes them."""
    low, high = np.array(BOX[0]), np.array(BOX[1])
    premise = []
    for j in range(3):
        centres = np.linspace(low[j], high[j], mfs)
        width = (high[j] - low[j]) / (mfs - 1)
        params = [[float(c), float(width)] for c in centres]  # gauss: (mean, sigma)
        premise.append([params] * n_outputs)
    rules = [list(rule) for rule in itertools.product(range(mfs), repeat=3)]
    if n_rules is not None:
        rules = [rules[i % len(rules)] for i in range(n_rules)]
    rng = np.random.default_rng(3)
    consequents = rng.uniform(-1e-3, 1e-3, size=(n_outputs, len(rules), 4))
    consequents[..., 3] += 0.01  # about 1 cm of sag
    return {
        "format": "cdpr.anfis/1",
        "hyper_parameters": {"mfs_per_input": mfs, "mf_type": mf_type},
        "mf_type": mf_type,
        "single_output": False,
        "input_range": [[low[j], high[j]] for j in range(3)],
        "output_range": [[0.0, 0.05]] * n_outputs,
        "rules": rules,
        "premise": premise,
        "consequents": consequents.tolist(),
        "history": None,
    }


def fis_texts(doc: dict[str, Any] | None = None) -> list[str]:
    return to_fis_texts(ANFIS.from_dict(doc or document()), name="probe")


def replaced(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def line_of(text: str, fragment: str) -> int:
    return next(
        number for number, line in enumerate(text.splitlines(), start=1) if fragment in line
    )


# Each case: what to replace in the first file, with what, and a word the message must hold.
FIRST_INPUT_RANGE = "Range=[-3.5 3.5]"
OUTPUT_RANGE = "Range=[0.0 0.05]"
FIRST_RULE = "1 1 2, 2 (1) : 1"
BAD_FIELDS = {
    "input range nan": (FIRST_INPUT_RANGE, "Range=[nan nan]", "Range"),
    "output range nan": (OUTPUT_RANGE, "Range=[nan nan]", "Range"),
    "input range infinite": (FIRST_INPUT_RANGE, "Range=[-inf inf]", "Range"),
    "output range infinite": (OUTPUT_RANGE, "Range=[-inf inf]", "Range"),
    "range of three": (FIRST_INPUT_RANGE, "Range=[0 1 2]", "Range"),
    "range of one": (FIRST_INPUT_RANGE, "Range=[5]", "Range"),
    "range reversed": (FIRST_INPUT_RANGE, "Range=[3.5 -3.5]", "Range"),
    "rule index 2.5": (FIRST_RULE, "1 1 2.5, 2 (1) : 1", "rule"),
    "rule index beyond the functions": (FIRST_RULE, "1 1 3, 2 (1) : 1", "rule"),
    "membership parameter nan": ("[7.0 -3.5]", "[nan -3.5]", "MF1"),
    "zero width": ("[7.0 -3.5]", "[0.0 -3.5]", "MF1"),
    "rule count 8.0": ("NumRules=8", "NumRules=8.0", "NumRules"),
    "full-width digit": ("NumInputs=3", "NumInputs=\uff13", "NumInputs"),
}


@pytest.mark.parametrize("case", sorted(BAD_FIELDS))
def test_the_parser_refuses_a_bad_field_naming_its_line(case: str) -> None:
    old, new, word = BAD_FIELDS[case]
    text = replaced(fis_texts()[0], old, new)
    with pytest.raises(
        ValueError,
        match=rf"line {line_of(text, new)}\b.*{word}|{word}.*"
        rf"line {line_of(text, new)}\b",
    ) as raised:
        from_fis_texts([text])
    assert getattr(raised.value, "line", None) == line_of(text, new)


def test_a_coefficient_beyond_float64_is_refused() -> None:
    text = fis_texts()[0]
    linear = next(line for line in text.splitlines() if "'linear'" in line)
    first = linear.split("[", 1)[1].split()[0]
    bad = replaced(text, linear, linear.replace(first, "1e999", 1))  # float() reads inf
    with pytest.raises(ValueError, match=rf"line {line_of(text, linear)}\b.*finite"):
        from_fis_texts([bad])


def test_the_parser_stops_at_the_rule_limit() -> None:
    text = fis_texts(document(n_rules=1001))[0]
    with pytest.raises(ValueError, match="1000 rules"):
        from_fis_texts([text], max_rules=1000)
    assert from_fis_texts([text]).n_rules_ == 1001  # no limit asked: read as written


def test_sane_files_still_read_back_exactly() -> None:
    model = ANFIS.from_dict(document())
    again = from_fis_texts(to_fis_texts(model))
    X = np.random.default_rng(0).uniform(BOX[0], BOX[1], size=(50, 3))
    assert_allclose(again.predict(X), model.predict(X), rtol=0, atol=0)


# -- the import route ---------------------------------------------------------------------
@pytest.fixture
def paper_id(client: TestClient, team: Team) -> str:
    response = client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    return str(response.json()["id"])


def upload(
    client: TestClient,
    team: Team,
    texts: list[str],
    *,
    robot_id: str,
    name: str = "probe",
    dataset_id: str | None = None,
) -> Any:
    files = [
        ("files", (f"probe_out{i + 1}.fis", text.encode(), "text/plain"))
        for i, text in enumerate(texts)
    ]
    data = {"robot_id": robot_id}
    if dataset_id is not None:
        data["dataset_id"] = dataset_id
    return client.post(
        f"/api/v1/models/{name}/versions/import",
        files=files,
        data=data,
        headers=team.headers("write"),
    )


def assert_nothing_stored(client: TestClient, team: Team, name: str = "probe") -> None:
    assert client.get(f"/api/v1/models/{name}", headers=team.headers("read")).status_code == 404


@pytest.mark.parametrize("case", sorted(BAD_FIELDS))
def test_the_import_refuses_a_bad_field_with_422_naming_file_and_line(
    client: TestClient, team: Team, paper_id: str, case: str
) -> None:
    old, new, _ = BAD_FIELDS[case]
    texts = fis_texts()
    texts[1] = replaced(texts[1], old, new)
    body = assert_problem(upload(client, team, texts, robot_id=paper_id), 422, field="files")
    line = line_of(texts[1], new)
    assert "probe_out2.fis" in body["detail"] and f"line {line}" in body["detail"], body
    assert body["errors"][0]["line"] == line and body["errors"][0]["file"] == "probe_out2.fis"
    assert_nothing_stored(client, team)


@pytest.mark.parametrize("with_dataset", [False, True])
def test_a_model_that_overflows_is_refused_before_it_is_stored(
    client: TestClient, team: Team, database: Database, paper_id: str, with_dataset: bool
) -> None:
    texts = fis_texts()
    linear = next(line for line in texts[0].splitlines() if "'linear'" in line)
    first = linear.split("[", 1)[1].split()[0]
    texts[0] = replaced(texts[0], linear, linear.replace(first, "1e308", 1))
    dataset_id = insert_dataset(database, paper_id) if with_dataset else None
    body = assert_problem(
        upload(client, team, texts, robot_id=paper_id, dataset_id=dataset_id), 422, field="files"
    )
    assert "finite" in body["detail"], body
    assert_nothing_stored(client, team)


def test_the_import_holds_a_model_to_the_training_limits(
    client: TestClient, team: Team, paper_id: str
) -> None:
    too_many_functions = fis_texts(document(mfs=MAX_MFS_PER_INPUT + 1))
    body = assert_problem(
        upload(client, team, too_many_functions, robot_id=paper_id), 422, field="files"
    )
    assert str(MAX_MFS_PER_INPUT) in body["detail"], body
    too_many_rules = fis_texts(document(n_rules=limits.MAX_RULES + 1))
    body = assert_problem(
        upload(client, team, too_many_rules, robot_id=paper_id), 422, field="files"
    )
    assert f"{limits.MAX_RULES} rules" in body["detail"], body
    assert_nothing_stored(client, team)
    at_the_limit = fis_texts(document(n_rules=limits.MAX_RULES))
    assert upload(client, team, at_the_limit, robot_id=paper_id).status_code == 201


# -- stored models that are broken or beyond the limits -------------------------------------
def store_raw(
    database: Database, team: Team, paper_id: str, name: str, parameters: dict[str, Any]
) -> None:
    """A version written straight into the tables, as an older release let it in."""
    parameters = {key: value for key, value in parameters.items() if key != "history"}
    team_id = _team_id(database, team)
    with database.write() as session:
        register_version(
            session,
            team_id=team_id,
            version=NewVersion(
                name=name,
                robot_name="paper",
                source="imported",
                parameters=parameters,
                settings={"format": "fis", "files": []},
                metrics={},
                lineage=Lineage(robot_id=paper_id),
            ),
        )


def _team_id(database: Database, team: Team) -> str:
    with database.read_session() as session:
        row = keys_repository.team_by_name(session, team.name)
        assert row is not None
        return str(row.id)


POISONED: dict[str, Callable[[], dict[str, Any]]] = {
    "beyond the rule limit": lambda: document(mfs=MAX_MFS_PER_INPUT + 1),
    "range of three": lambda: {**document(), "input_range": [[0, 1, 2]] * 3},
    "range of one": lambda: {**document(), "input_range": [[5]] * 3},
    "premise of another shape": lambda: {**document(), "premise": document()["premise"][:2]},
}


@pytest.mark.parametrize("case", sorted(POISONED))
def test_a_stored_model_that_cannot_be_used_is_a_4xx_wherever_it_is_used(
    client: TestClient, team: Team, database: Database, paper_id: str, case: str
) -> None:
    store_raw(database, team, paper_id, "poisoned", POISONED[case]())
    read = team.headers("read")
    ik = client.post(
        f"/api/v1/robots/{paper_id}/ik",
        headers=read,
        json={"poses": [[0, 0, 1]], "surrogate": "poisoned/1"},
    )
    body = assert_problem(ik, 422, field="surrogate")
    assert "poisoned/1" in body["detail"]
    trajectory = client.post(
        f"/api/v1/robots/{paper_id}/trajectories/evaluate",
        headers=read,
        json={"path": {"type": "ellipse", "nodes": 10}, "surrogate": "poisoned/1"},
    )
    assert_problem(trajectory, 422, field="surrogate")
    batch = client.post(
        f"/api/v1/robots/{paper_id}/trajectories/batches",
        headers=team.headers("write"),
        json={"paths": [{"path": {"type": "ellipse", "nodes": 10}}], "surrogate": "poisoned/1"},
    )
    assert_problem(batch, 422, field="surrogate")
    for kind in ("response_surface", "error_histogram"):
        assert_problem(
            client.get(f"/api/v1/models/poisoned/versions/1/plots/{kind}", headers=read), 409
        )
    assert_problem(
        client.get("/api/v1/models/poisoned/versions/1/export?format=fis", headers=read), 409
    )
    # The stored document itself can still be read and exported as it is.
    assert client.get("/api/v1/models/poisoned/versions/1/export", headers=read).status_code == 200


def test_a_stored_model_with_nan_ranges_is_a_4xx(
    client: TestClient, team: Team, database: Database, paper_id: str
) -> None:
    if not database.is_sqlite:
        pytest.skip("PostgreSQL's jsonb cannot hold NaN: such a model was never stored there")
    poisoned = {**document(), "input_range": [[float("nan"), float("nan")]] * 3}
    team_id = _team_id(database, team)
    with database.write() as session:
        model = models_repository.lock_or_create_model(
            session, team_id=team_id, name="nan-range", robot_name="paper"
        )
        models_repository.add_version(
            session,
            model_id=model.id,
            version=1,
            source="imported",
            robot_id=paper_id,
            dataset_id=None,
            job_id=None,
            code_version="old",
            settings={},
            parameters=poisoned,
            checksum="0" * 64,
            metrics={},
            history=None,
            description="",
            tags=[],
            created_at=utc_now(),
        )
    ik = client.post(
        f"/api/v1/robots/{paper_id}/ik",
        headers=team.headers("read"),
        json={"poses": [[0, 0, 1]], "surrogate": "nan-range/1"},
    )
    assert_problem(ik, 422, field="surrogate")


# -- bounded memory at use and at import ---------------------------------------------------
def test_a_surrogate_predicts_in_blocks_of_bounded_size(monkeypatch: pytest.MonkeyPatch) -> None:
    model = ANFIS.from_dict(document(mfs=4))
    rows = limits.prediction_rows(model, budget=64 * 1024)
    assert 1 <= rows < 1000
    seen: list[int] = []
    original = ANFIS.predict

    def spy(self: ANFIS, X: Any) -> Any:
        seen.append(len(X))
        return original(self, X)

    X = np.random.default_rng(1).uniform(BOX[0], BOX[1], size=(5000, 3))
    expected = model.predict(X)
    monkeypatch.setattr(limits, "PREDICTION_BLOCK_BYTES", 64 * 1024)
    monkeypatch.setattr(ANFIS, "predict", spy)
    surrogate = surrogates.Surrogate(
        reference="m/1", name="m", version=1, version_id="x", model=model
    )
    # Equal to rounding: the matrix products of another block size add in another order.
    assert_allclose(surrogate.predict(X), expected, rtol=1e-13, atol=0)
    assert max(seen) == rows and sum(seen) == 5000


@pytest.mark.parametrize("keep_errors", [True, False])
def test_the_import_metrics_equal_the_whole_array_ones_and_are_read_in_chunks(
    client: TestClient,
    team: Team,
    database: Database,
    paper_id: str,
    monkeypatch: pytest.MonkeyPatch,
    keep_errors: bool,
) -> None:
    dataset_id = insert_dataset(database, paper_id, n_train=150, n_check=50)
    texts = fis_texts()
    model = from_fis_texts(texts)
    X, Y = sag_data()
    expected = evaluate(model, {"train": (X[:150], Y[:150]), "check": (X[150:200], Y[150:200])})
    seen: list[int] = []
    original = ANFIS.predict

    def spy(self: ANFIS, inputs: Any) -> Any:
        seen.append(len(inputs))
        return original(self, inputs)

    monkeypatch.setattr(limits, "PREDICTION_BLOCK_BYTES", 16 * 1024)
    monkeypatch.setattr(evaluation, "METRIC_ERRORS_KEPT_BYTES", 10**9 if keep_errors else 0)
    monkeypatch.setattr(ANFIS, "predict", spy)
    response = upload(client, team, texts, robot_id=paper_id, dataset_id=dataset_id)
    assert response.status_code == 201, response.text
    metrics = response.json()["metrics"]
    block = limits.prediction_rows(model, budget=16 * 1024)
    assert block < 50 and max(seen) <= block
    assert set(metrics) == {"train", "check", "position_error"}  # and its score at the effector
    for split in ("train", "check"):
        got, want = metrics[split], expected[split]
        assert got["n"] == want["n"]
        for measure in ("rmse", "mae", "max_abs_error", "r"):
            assert_allclose(got[measure], want[measure], rtol=1e-12, atol=0)
        assert got["histogram"]["counts"] == want["histogram"]["counts"]
        assert_allclose(got["histogram"]["edges"], want["histogram"]["edges"], rtol=1e-12, atol=0)
