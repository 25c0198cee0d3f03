"""service.models.surrogates: references resolved in the caller's team with one query per request,
models rebuilt once per process and version, an alias move seen at once."""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from sqlalchemy import update
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.anfis import ANFIS
from service.db.engine import Database
from service.db.tables import ModelVersion, RobotRevision
from service.kit.errors import InvalidInput, NotFound
from service.kit.security import Principal
from service.models import repository, surrogates
from service.models.aliases import put_alias
from service.models.registry import Lineage, NewVersion, parameters_of, register_version
from tests.service.conftest import JobQueue, Team
from tests.service.test_models import insert_dataset, sag_data, train


@cache
def fitted(seed: int) -> ANFIS:
    X, Y = sag_data()
    return ANFIS(mfs_per_input=2, init="fcm", seed=seed, epochs=2).fit(X[:60], Y[:60])


@pytest.fixture
def principal(client: TestClient, team: Team, database: Database) -> Principal:
    robot_id = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()[
        "id"
    ]
    with database.read_session() as session:
        row = session.get(RobotRevision, robot_id)
        assert row is not None
        return Principal(team_id=row.team_id, team_name=team.name, scope="read", key_id=robot_id)


def register(database: Database, principal: Principal, seed: int, *, name: str = "sag") -> int:
    assert principal.key_id is not None  # the robot's id, kept there by the fixture
    with database.write() as session:
        row = register_version(
            session,
            team_id=principal.team_id,
            version=NewVersion(
                name=name,
                robot_name="paper",
                source="imported",
                parameters=parameters_of(fitted(seed)),
                settings={},
                metrics={},
                lineage=Lineage(robot_id=principal.key_id),
            ),
        )
        return row.version


def alias(database: Database, principal: Principal, name: str, version: int) -> None:
    with database.write() as session:
        put_alias(session, principal, "sag", name, version)


def load(
    database: Database, principal: Principal, reference: str, cache: surrogates.SurrogateCache
) -> surrogates.Surrogate:
    with database.read_session() as session:
        return surrogates.load(session, principal, reference, presets.paper(), cache=cache)


def test_references_resolve_and_models_are_rebuilt_once(
    database: Database, principal: Principal
) -> None:
    for seed in (1, 2, 3):
        register(database, principal, seed)
    alias(database, principal, "production", 2)
    cache = surrogates.SurrogateCache()
    points = sag_data()[0][:20]
    for reference, version in (("sag/1", 1), ("sag@production", 2), ("sag", 3), ("sag/2", 2)):
        found = load(database, principal, reference, cache)
        assert (found.name, found.version) == ("sag", version)
        assert_allclose(found.predict(points), fitted(version).predict(points), rtol=0, atol=0)
    assert cache.loads == 3  # version 2 was rebuilt once for two references
    for _ in range(3):
        load(database, principal, "sag@production", cache)
    assert cache.loads == 3
    assert found.predict(points[0]).shape == (1, 4)


def test_an_alias_move_is_seen_by_every_process_on_its_next_request(
    database: Database, principal: Principal
) -> None:
    for seed in (1, 2):
        register(database, principal, seed)
    alias(database, principal, "production", 1)
    process_a, process_b = surrogates.SurrogateCache(), surrogates.SurrogateCache()
    assert load(database, principal, "sag@production", process_a).version == 1
    assert load(database, principal, "sag@production", process_b).version == 1
    alias(database, principal, "production", 2)  # moved through "process a"
    assert load(database, principal, "sag@production", process_b).version == 2
    assert load(database, principal, "sag@production", process_a).version == 2


def test_unknown_other_team_and_wrong_robot(
    database: Database, principal: Principal, make_team: object
) -> None:
    register(database, principal, 1)
    cache = surrogates.SurrogateCache()
    for reference in ("sag/2", "sag@production", "other", "other/1"):
        with pytest.raises(NotFound) as raised:
            load(database, principal, reference, cache)
        assert raised.value.errors is not None and raised.value.errors[0]["field"] == "surrogate"
    stranger = Principal(
        team_id="00000000-0000-0000-0000-000000000000", team_name="x", scope="read", key_id=None
    )
    with pytest.raises(NotFound):
        load(database, stranger, "sag/1", cache)
    with database.read_session() as session:
        with pytest.raises(InvalidInput, match="robot 'paper', not 'site-b'"):
            surrogates.load(
                session,
                principal,
                "sag/1",
                presets.paper().with_changes(name="site-b"),
                cache=cache,
            )
        with pytest.raises(InvalidInput, match="4 outputs"):
            three = presets.paper().with_changes(
                anchors=np.array([[4.0, 4, 4], [-4, 4, 4], [0, -4, 4]])
            )
            surrogates.load(session, principal, "sag/1", three, cache=cache)


def test_an_archived_version_never_resolves_by_alias(
    database: Database, principal: Principal
) -> None:
    register(database, principal, 1)
    alias(database, principal, "production", 1)
    # The routes refuse to archive an aliased version; the resolution holds on its own too.
    with database.write() as session:
        model = repository.model_by_name(session, team_id=principal.team_id, name="sag")
        assert model is not None
        session.execute(
            update(ModelVersion)
            .where(ModelVersion.model_id == model.id)
            .values(archived_at=ModelVersion.created_at)
        )
        assert (
            repository.resolve_alias(
                session, team_id=principal.team_id, name="sag", alias_name="production"
            )
            is None
        )
    cache = surrogates.SurrogateCache()
    with pytest.raises(NotFound):
        load(database, principal, "sag@production", cache)
    with pytest.raises(NotFound):
        load(database, principal, "sag", cache)
    assert load(database, principal, "sag/1", cache).version == 1


def test_the_cache_is_bounded() -> None:
    cache = surrogates.SurrogateCache(max_entries=2)
    model = fitted(1)
    for version in (1, 2, 3):
        cache.put(("team", "sag", version), f"id-{version}", model)
    assert cache.get(("team", "sag", 1), "id-1") is None
    assert cache.get(("team", "sag", 3), "id-3") is model
    assert cache.get(("team", "sag", 3), "another id") is None


def test_the_cache_belongs_to_the_app_that_serves_the_request(
    database: Database, principal: Principal, team: Team, client: TestClient, make_client: object
) -> None:
    register(database, principal, 1)
    other = make_client()  # type: ignore[operator]
    robot_id = principal.key_id
    body = {"poses": [[0.0, 0.0, 1.0]], "surrogate": "sag/1", "fields": ["sag_predicted"]}
    for _ in range(2):
        response = client.post(
            f"/api/v1/robots/{robot_id}/ik", json=body, headers=team.headers("read")
        )
        assert response.status_code == 200, response.text
    cache = client.app.state.surrogates.cache  # type: ignore[attr-defined]
    assert cache.loads == 1 and other.app.state.surrogates.cache.loads == 0
    # Without a cache (a job's one load) nothing is kept anywhere.
    with database.read_session() as session:
        found = surrogates.load(session, principal, "sag/1", presets.paper())
    assert found.version == 1 and cache.loads == 1


def test_ik_flags_poses_outside_the_models_box_and_falls_back_to_the_exact_solve(
    database: Database, principal: Principal, team: Team, client: TestClient
) -> None:
    register(database, principal, 1)
    low, high = fitted(1).input_range_[:, 0], fitted(1).input_range_[:, 1]
    inside = (0.5 * (low + high)).tolist()
    poses = [inside, [3.3, 3.3, 1.0], [0.0, 0.0, 2.9]]
    url = f"/api/v1/robots/{principal.key_id}/ik"
    body: dict[str, Any] = {"poses": poses, "surrogate": "sag/1"}
    plain = client.post(url, json=body, headers=team.headers("read"))
    assert plain.status_code == 200, plain.text
    answer = plain.json()
    assert answer["out_of_domain"] == [False, True, True]
    assert answer["sag_predicted"][1] != answer["sag_length"][1]
    body["surrogate_fallback"] = True
    body["fields"] = ["sag_length", "cable_length", "sag_predicted", "cable_length_predicted"]
    fallback = client.post(url, json=body, headers=team.headers("read")).json()
    assert "out_of_domain" not in fallback
    assert fallback["sag_predicted"][0] == answer["sag_predicted"][0]
    for row in (1, 2):
        assert fallback["sag_predicted"][row] == fallback["sag_length"][row]
        assert_allclose(
            fallback["cable_length_predicted"][row], fallback["cable_length"][row], rtol=1e-12
        )


def test_the_default_training_learns_the_horizontal_force_and_predicts_sag(
    database: Database, principal: Principal, team: Team, client: TestClient, job_queue: JobQueue
) -> None:
    """No `anfis` block: the version records the target it learned, its parameters carry the
    physics, its metrics are of the sag and the IK answer's predicted sag is never negative;
    the seed's target stays available as `sag`."""
    robot_id = principal.key_id
    assert robot_id is not None
    dataset_id = insert_dataset(database, robot_id)
    units = {}
    for name, anfis in (("hforce", {"epochs": 3}), ("seed", {"target": "sag", "epochs": 3})):
        units[name] = train(
            client,
            team,
            job_queue,
            name=name,
            robot_id=robot_id,
            dataset_id=dataset_id,
            anfis=anfis,
        )["progress"]["rmse_unit"]
    assert units == {"hforce": "ln H", "seed": "m"}  # what the training curves measure
    version = client.get("/api/v1/models/hforce/versions/1", headers=team.headers("read")).json()
    # An uploaded dataset's statics is unknown: the projection is onto the exact (coupled) one.
    assert version["settings"]["target"] == "horizontal_force"
    assert version["settings"]["target_statics"] == "coupled"
    assert version["settings"]["method"] == "lm"
    assert version["parameters"]["target"]["kind"] == "horizontal_force"
    X, Y = sag_data()
    model = ANFIS.from_dict(version["parameters"])
    errors = model.predict(X[120:160]) - Y[120:160]
    assert_allclose(
        version["metrics"]["check"]["rmse"], np.sqrt(np.mean(errors**2, axis=0)), rtol=1e-12
    )
    seed = client.get("/api/v1/models/seed/versions/1", headers=team.headers("read")).json()
    assert seed["settings"]["target"] == "sag" and "target" not in seed["parameters"]
    body = {"poses": X[:20].tolist(), "surrogate": "hforce/1", "fields": ["sag_predicted"]}
    answer = client.post(f"/api/v1/robots/{robot_id}/ik", json=body, headers=team.headers("read"))
    assert answer.status_code == 200, answer.text
    assert np.min(np.array(answer.json()["sag_predicted"], dtype=float)) >= 0.0
    # Its training curves are drawn in its own units (ln H), not as millimetres.
    plot = client.get(
        "/api/v1/models/hforce/versions/1/plots/training_curves", headers=team.headers("read")
    )
    assert plot.status_code == 200 and plot.content[:8] == b"\x89PNG\r\n\x1a\n"


def test_auto_is_the_horizontal_force_where_there_is_a_catenary_to_invert() -> None:
    from cdpr.robot import Cable
    from service.models.jobs import resolve_target

    paper = presets.paper()
    weightless = paper.with_changes(cable=Cable(linear_density=0.0))
    catenary = {"cable_model": "catenary", "statics": "decoupled"}
    auto = "auto"
    assert resolve_target(auto, catenary, paper) == "horizontal_force"
    assert resolve_target(auto, None, paper) == "horizontal_force"  # measurements
    assert resolve_target(auto, {"cable_model": "straight"}, paper) == "sag"
    assert resolve_target(auto, catenary, weightless) == "sag"
    assert resolve_target(auto, catenary, None) == "sag"
    assert resolve_target("sag", catenary, paper) == "sag"
