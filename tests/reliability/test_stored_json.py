"""Issue 23, item 2: stored JSON reads back as written on both backends. On PostgreSQL, jsonb
turned 2.5e55 into the 56-digit integer 25000…0, which orjson cannot answer: every list of the
team was 500 for good. Floats stay floats, non-finite values are stored (and answered) as null,
and a row written before the codec (the big integer in jsonb) reads back as the float."""

from __future__ import annotations

import math
from typing import Any

import pytest
from sqlalchemy import text
from starlette.testclient import TestClient

from service.db import jsoncodec
from service.db.engine import Database
from service.db.tables import Dataset, Job
from service.keys import repository as keys_repository
from tests.service.conftest import Team

VALUES: dict[str, Any] = {
    "huge": 2.5e55,
    "e16": 1e16,
    "max": 1.7976931348623157e308,
    "negative": -3.25e200,
    "tiny": 5e-324,
    "small": 1.5e-7,
    "one": 1.0,
    "int": 123456789012345678,
    "nested": [{"x": 6.02e23, "name": 'say "1e+5"'}],
}


def _team_id(database: Database, team: Team) -> str:
    with database.read_session() as session:
        row = keys_repository.team_by_name(session, team.name)
        assert row is not None
        return row.id


@pytest.mark.parametrize(
    "value",
    [2.5e55, 1e16, 1.7976931348623157e308, 1e22, 123.0, 1e-300, -9.999999999999999e99, 7],
)
def test_the_codec_keeps_floats_floats(value: float) -> None:
    back = jsoncodec.loads(jsoncodec.dumps({"v": value}))["v"]
    assert back == value and type(back) is type(value)


def test_the_codec_writes_non_finite_as_null_and_wide_ints_as_floats() -> None:
    data = {"nan": math.nan, "inf": -math.inf, "wide": 10**30}
    assert jsoncodec.loads(jsoncodec.dumps(data)) == {"nan": None, "inf": None, "wide": 1e30}
    # A legacy row with a 56-digit integer (what jsonb made of 2.5e55) reads as the float.
    assert jsoncodec.loads('{"a": 2' + "0" * 55 + "}") == {"a": 2e55}


def test_job_and_dataset_json_round_trip_through_the_api(
    database: Database, client: TestClient, team: Team
) -> None:
    team_id = _team_id(database, team)
    robot = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()
    with database.write() as session:
        job = Job(
            team_id=team_id,
            kind="trajectory_batch",
            status="succeeded",
            params={"request": VALUES},
            result={"summaries": [VALUES], "nan": math.nan},
            progress={"fraction": 1.0},
        )
        session.add(job)
        session.flush()
        dataset = Dataset(
            team_id=team_id,
            robot_id=robot["id"],
            name="huge",
            source="uploaded",
            spec={"file": VALUES},
            n_cables=4,
            job_id=None,
        )
        session.add(dataset)
        session.flush()
        job_id, dataset_id = job.id, dataset.id
    headers = team.headers("read")
    listed = client.get("/api/v1/jobs", headers=headers)
    assert listed.status_code == 200, listed.text
    one = client.get(f"/api/v1/jobs/{job_id}", headers=headers)
    assert one.status_code == 200, one.text
    assert one.json()["params"]["request"] == VALUES
    assert one.json()["result"] == {"summaries": [VALUES], "nan": None}
    assert client.get("/api/v1/datasets", headers=headers).status_code == 200
    got = client.get(f"/api/v1/datasets/{dataset_id}", headers=headers)
    assert got.status_code == 200, got.text
    assert got.json()["spec"] == {"file": VALUES}


def test_a_row_written_before_the_codec_reads_back(database: Database, team: Team) -> None:
    team_id = _team_id(database, team)
    with database.write() as session:
        job = Job(team_id=team_id, kind="trajectory_batch", params={})
        session.add(job)
        session.flush()
        job_id = job.id
        # What the old serializer sent for 2.5e55: PostgreSQL's jsonb keeps it as 25000…0.
        cast = "CAST(:p AS jsonb)" if not database.is_sqlite else ":p"
        session.execute(
            text(f"UPDATE jobs SET params = {cast} WHERE id = :id"),
            {"p": '{"a": 2.5e55, "b": 2' + "0" * 40 + "}", "id": job_id},
        )
    with database.read_session() as session:
        params = session.get(Job, job_id).params  # type: ignore[union-attr]
    assert params == {"a": 2.5e55, "b": 2e40}
    assert all(type(value) is float for value in params.values())
