"""The OpenAPI document describes itself: every operation, parameter and schema property has a
description, every request body an example, and every example works when sent.

Rules, decided here:

- An operation needs a non-empty ``description`` (FastAPI takes it from the docstring); the
  ``summary`` alone (FastAPI makes one of the function's name) does not count.
- Every property of every schema in ``components/schemas`` needs its *own* description, also a
  property whose schema is a ``$ref`` (or ``allOf``/``anyOf`` of one and null) to a described
  model: the same model plays several roles (``DatasetSummary.train`` and ``.check`` are both a
  ``SplitSummary``) and only the property can say which. Inline schemas of multipart bodies are
  held to the same rule; every parameter needs a description too.
- Every ``application/json`` and ``text/csv`` request body has at least one example, on the
  media type (``example``/``examples``) or on its schema (``examples``, from
  ``json_schema_extra``). A multipart body that carries a binary file (``.fis`` import, CSV
  upload as a file) has no example, since OpenAPI cannot hold a file's bytes; its ``text/csv``
  twin has one and is sent.
- Every example is sent, with an admin token, to an app in which the test first made what the
  examples name: the `paper` robot (``robot_id``), a ready dataset, the model `paper-sag` with a
  trained version 1 and the alias `production`. Ids in examples are placeholders: the test puts
  the dataset it made in place of ``dataset_id``; every other value is sent as written. Every
  example must answer 2xx: none needs a 4xx allowance (the test can make every object an
  example names).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
from starlette.testclient import TestClient

from service.app import create_app
from service.kit.settings import Settings
from tests.service.conftest import JobQueue, Team

METHODS = ("get", "put", "post", "delete", "patch", "head", "options")
# Path parameters of the operations that take a body, filled with the objects made below.
PATH_VALUES = {"robot_id": "paper", "name": "paper-sag", "version": "1", "alias": "production"}


@pytest.fixture(scope="module")
def document() -> dict[str, Any]:
    # Only the document is asked of this app: it never touches its database.
    return create_app(Settings(database_url="sqlite://", auth="off")).openapi()


def _operations(document: dict[str, Any]) -> Iterator[tuple[str, str, dict[str, Any]]]:
    for path, item in document["paths"].items():
        for method, operation in item.items():
            if method in METHODS:
                yield method.upper(), path, operation


def _resolve(document: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    """The schema a ``$ref`` (or an ``allOf`` of one ``$ref``) points at; others unchanged."""
    while True:
        if "$ref" in schema:
            schema = document["components"]["schemas"][schema["$ref"].rsplit("/", 1)[-1]]
        elif len(schema.get("allOf", [])) == 1 and "properties" not in schema:
            schema = schema["allOf"][0]
        else:
            return schema


def _examples(document: dict[str, Any], media: dict[str, Any]) -> list[Any]:
    """The examples of a request body's media type: its own, else its schema's."""
    if "example" in media:
        return [media["example"]]
    if media.get("examples"):
        return [entry.get("value") for entry in media["examples"].values()]
    schema = _resolve(document, media.get("schema", {}))
    if "examples" in schema:
        return list(schema["examples"])
    return [schema["example"]] if "example" in schema else []


def _undescribed_properties(document: dict[str, Any]) -> tuple[int, list[str]]:
    """(properties, the names of those without a description) over components/schemas and
    the inline schemas of request bodies."""
    schemas: dict[str, dict[str, Any]] = dict(document["components"]["schemas"])
    for method, path, operation in _operations(document):
        for media_type, media in operation.get("requestBody", {}).get("content", {}).items():
            if "properties" in media.get("schema", {}):
                schemas[f"{method} {path} ({media_type})"] = media["schema"]
    total, missing = 0, []
    for name, schema in schemas.items():
        for prop, prop_schema in schema.get("properties", {}).items():
            total += 1
            if not str(prop_schema.get("description", "")).strip():
                missing.append(f"{name}.{prop}")
    return total, missing


def test_every_operation_has_a_description(document: dict[str, Any]) -> None:
    operations = list(_operations(document))
    missing = [
        f"{method} {path}"
        for method, path, operation in operations
        if not str(operation.get("description", "")).strip()
    ]
    assert len(operations) >= 40  # the document really was walked
    assert not missing, (
        f"{len(missing)} of {len(operations)} operations have no description: {missing}"
    )


def test_every_parameter_has_a_description(document: dict[str, Any]) -> None:
    parameters = [
        (method, path, parameter)
        for method, path, operation in _operations(document)
        for parameter in operation.get("parameters", [])
    ]
    missing = [
        f"{method} {path} {parameter['in']} {parameter['name']}"
        for method, path, parameter in parameters
        if not str(parameter.get("description", "")).strip()
    ]
    assert len(parameters) >= 50
    assert not missing, (
        f"{len(missing)} of {len(parameters)} parameters have no description: {missing}"
    )


def test_every_schema_property_has_a_description(document: dict[str, Any]) -> None:
    total, missing = _undescribed_properties(document)
    assert total >= 250
    assert not missing, (
        f"{len(missing)} of {total} schema properties have no description: {missing}"
    )


def test_the_rules_see_what_is_missing() -> None:
    """The walks above find what they look for (so that they can fail)."""
    document = {
        "paths": {
            "/a": {
                "post": {
                    "summary": "A",
                    "parameters": [],
                    "requestBody": {
                        "content": {
                            "application/json": {"schema": {"$ref": "#/components/schemas/A"}}
                        }
                    },
                }
            }
        },
        "components": {
            "schemas": {
                "A": {
                    "properties": {
                        "b": {"$ref": "#/components/schemas/B"},
                        "c": {"type": "integer", "description": "C"},
                    }
                },
                "B": {"description": "A B", "properties": {}},
            }
        },
    }
    assert _undescribed_properties(document) == (2, ["A.b"])
    media = document["paths"]["/a"]["post"]["requestBody"]["content"]["application/json"]
    assert _examples(document, media) == []
    document["components"]["schemas"]["A"]["examples"] = [{"c": 1}]
    assert _examples(document, media) == [{"c": 1}]


def _bodies(document: dict[str, Any]) -> Iterator[tuple[str, str, str, list[Any]]]:
    """(method, path, media type, examples) of every JSON and CSV request body."""
    for method, path, operation in _operations(document):
        for media_type, media in operation.get("requestBody", {}).get("content", {}).items():
            if media_type in ("application/json", "text/csv"):
                yield method, path, media_type, _examples(document, media)


def test_every_json_and_csv_body_has_an_example(document: dict[str, Any]) -> None:
    bodies = list(_bodies(document))
    missing = [
        f"{method} {path} ({media_type})"
        for method, path, media_type, examples in bodies
        if not examples
    ]
    assert len(bodies) >= 11
    assert not missing, f"{len(missing)} of {len(bodies)} request bodies have no example: {missing}"


@pytest.fixture
def world(
    make_client: Callable[..., TestClient], team: Team, job_queue: JobQueue
) -> tuple[TestClient, dict[str, str], str]:
    """An app holding what the examples name: (client, admin headers, the dataset's id)."""
    client = make_client()
    headers = team.headers("admin")
    assert client.post("/api/v1/robots/presets/paper", headers=headers).status_code == 201
    dataset = client.post(
        "/api/v1/robots/paper/datasets",
        headers=headers,
        json={"n_train": 40, "n_check": 10, "seed": 7},
    )
    assert dataset.status_code == 202, dataset.text
    dataset_id = dataset.json()["dataset_id"]
    training = client.post(
        "/api/v1/models",
        headers=headers,
        json={
            "name": "paper-sag",
            "robot_id": "paper",
            "dataset_id": dataset_id,
            "anfis": {"mfs_per_input": 2, "epochs": 2},
        },
    )
    assert training.status_code == 202, training.text
    # The training waits for the dataset's job: claimed before it ends, it is `skipped` once.
    assert "succeeded" in job_queue.run().values()
    version = client.get("/api/v1/models/paper-sag/versions/1", headers=headers)
    assert version.status_code == 200, version.text
    alias = client.put(
        "/api/v1/models/paper-sag/aliases/production",
        headers=headers,
        json={"version": 1, "force": True},  # a model this small fails the gate
    )
    assert alias.status_code == 200, alias.text
    return client, headers, dataset_id


def test_every_example_is_accepted(
    document: dict[str, Any], world: tuple[TestClient, dict[str, str], str], job_queue: JobQueue
) -> None:
    client, headers, dataset_id = world
    sent, refused = 0, []
    for method, path, media_type, examples in _bodies(document):
        url = path.format(**PATH_VALUES)
        for example in examples:
            if media_type == "application/json":
                body = dict(example)
                if "dataset_id" in body:
                    body["dataset_id"] = dataset_id
                response = client.request(method, url, headers=headers, json=body)
            else:
                response = client.request(
                    method,
                    url,
                    content=str(example).encode(),
                    headers={**headers, "Content-Type": media_type},
                )
            sent += 1
            if not 200 <= response.status_code < 300:
                refused.append(
                    f"{method} {url} ({media_type}) {example!r}: "
                    f"{response.status_code} {response.text[:300]}"
                )
    assert sent >= 11
    assert not refused, f"{len(refused)} of {sent} examples refused: {refused}"
    # The jobs the examples submitted (datasets, a training, a trajectory batch) run to success.
    outcomes = job_queue.run()
    assert len(outcomes) >= 4
    jobs = [client.get(f"/api/v1/jobs/{job_id}", headers=headers).json() for job_id in outcomes]
    failed = [
        (job["kind"], job["status"], job["error"]) for job in jobs if job["status"] != "succeeded"
    ]
    assert not failed, (
        f"{len(failed)} of {len(jobs)} jobs of the examples did not succeed: {failed}"
    )
