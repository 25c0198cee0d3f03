"""Trajectory batches write their artifacts path by path into files and copy them into the
database in chunks: the bytes equal those of the former in-memory build, on every backend."""

from __future__ import annotations

import csv
import io
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.reasons import ik_reasons, unit_hints
from cdpr.trajectory import TrajectoryEvaluation
from service.db.engine import Database
from service.db.tables import Job, utc_now
from service.kit.responses import dumps
from service.trajectories import batch
from service.trajectories.jobs import store_artifact
from service.trajectories.service import evaluate_path
from tests.service.conftest import JobQueue, Team
from tests.service.test_trajectory_batches import PATHS


# The in-memory build as it was before streaming (service/trajectories/batch.py at f6ac7b4),
# kept as the reference the streamed bytes must equal; since then with the `reason` of every
# node (after `status` in the CSV; `reason` and `hints` last in each path's JSON).
def _cells(values: np.ndarray | None, row: int) -> list[Any]:
    if values is None:
        return []
    return [None if not np.isfinite(v) else float(v) for v in values[row]]


def old_to_csv(
    named: list[tuple[str, TrajectoryEvaluation]], n_cables: int, reasons: list[np.ndarray]
) -> bytes:
    fields = [
        "chord_length",
        "cable_length",
        "sag_length",
        "tension_anchor",
        "tension_effector",
        "sag_predicted",
        "error",
    ]
    header = [
        "path",
        "name",
        "node",
        "x",
        "y",
        "z",
        "time",
        "segment",
        "in_workspace",
        "status",
        "reason",
    ] + [f"{field}_{c + 1}" for field in fields for c in range(n_cables)]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for index, (name, result) in enumerate(named):
        ik, path = result.ik, result.path
        status = np.asarray(ik.status)
        columns = [
            ik.chord_length,
            ik.cable_length,
            ik.sag_length,
            ik.tension_anchor,
            ik.tension_effector,
            result.sag_predicted,
            result.error,
        ]
        blank = [None] * n_cables
        for node in range(path.nodes.shape[0]):
            time = None if path.time is None else float(path.time[node])
            row: list[Any] = [
                index,
                name,
                node,
                *map(float, path.nodes[node]),
                time,
                int(path.segment[node]),
                bool(result.in_workspace[node]),
                str(status[node]),
                reasons[index][node],
            ]
            for values in columns:
                row += _cells(values, node) if values is not None else blank
            writer.writerow(["" if cell is None else cell for cell in row])
    return buffer.getvalue().encode("utf-8")


def old_to_json(
    robot_id: str,
    request: batch.TrajectoryBatchRequest,
    named: list[tuple[str, TrajectoryEvaluation]],
    reasons: list[np.ndarray],
    hints: list[list[str]],
) -> bytes:
    from service.trajectories.service import columns

    return dumps(
        {
            "robot_id": robot_id,
            "paths": [
                {
                    "name": name,
                    **columns(result, robot_id, batch.single(request, index)),
                    "reason": reasons[index].tolist(),
                    "hints": hints[index],
                }
                for index, (name, result) in enumerate(named)
            ],
        }
    )


def _reference(robot_id: str, body: dict[str, Any]) -> dict[str, bytes]:
    request = batch.TrajectoryBatchRequest.model_validate(body)
    robot = presets.paper()
    paths = batch.build_paths(request, robot.n_cables)
    named, reasons, hints = [], [], []
    for index, (name, path) in enumerate(zip(batch.names(request), paths, strict=True)):
        result = evaluate_path(robot, batch.single(request, index), path)
        ik, reason = ik_reasons(robot, result.ik)
        named.append((name, replace(result, ik=ik)))
        reasons.append(reason)
        hints.append(unit_hints(robot, ik.poses, reason, noun="nodes"))
    return {
        "results.csv": old_to_csv(named, robot.n_cables, reasons),
        "results.json": old_to_json(robot_id, request, named, reasons, hints),
    }


@pytest.mark.parametrize(
    "body",
    [
        {"paths": PATHS, "tension_method": "lp"},
        {
            "paths": [
                {
                    # Control characters are refused in names (issue 23): quotes, commas, non-ASCII.
                    "name": 'say "quotes", commas, and é',
                    "path": {"type": "ellipse", "nodes": 7},
                }
            ]
        },
    ],
)
def test_streamed_artifacts_equal_the_in_memory_build(
    client: TestClient, team: Team, job_queue: JobQueue, body: dict[str, Any]
) -> None:
    robot_id = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()[
        "id"
    ]
    job_id = client.post(
        f"/api/v1/robots/{robot_id}/trajectories/batches", json=body, headers=team.headers("write")
    ).json()["job_id"]
    outcome = job_queue.run()
    job = client.get(f"/api/v1/jobs/{job_id}", headers=team.headers("read")).json()
    assert outcome == {job_id: "succeeded"}, job
    expected = _reference(robot_id, body)
    for name, data in expected.items():
        got = client.get(f"/api/v1/jobs/{job_id}/artifacts/{name}", headers=team.headers("read"))
        assert got.status_code == 200
        assert got.content == data, name
    listed = client.get(f"/api/v1/jobs/{job_id}/artifacts", headers=team.headers("read")).json()
    assert {item["name"]: item["bytes"] for item in listed["items"]} == {
        name: len(data) for name, data in expected.items()
    }


@pytest.mark.parametrize("size", [0, 1, 7, 1000])
def test_store_artifact_copies_every_byte_in_chunks(
    client: TestClient, team: Team, database: Database, size: int
) -> None:
    from sqlalchemy import select

    from service.db.tables import JobArtifact
    from service.db.tables import Team as TeamRow

    data = (bytes(range(256)) * (size // 256 + 1))[:size]  # NUL, backslashes, every byte
    with database.write() as session:
        team_id = session.execute(select(TeamRow.id).where(TeamRow.name == team.name)).scalar_one()
        job = Job(
            team_id=team_id,
            kind="trajectory_batch",
            status="running",
            params={},
            created_at=utc_now(),
        )
        session.add(job)
        session.flush()
        job_id = job.id
        file = io.BytesIO(b"skipped" + data)
        file.seek(7)
        assert (
            store_artifact(
                session,
                job_id=job_id,
                name="x.bin",
                media_type="application/octet-stream",
                file=file,
                chunk=3,
            )
            == size
        )
    with database.read_session() as session:
        row = session.get(JobArtifact, (job_id, "x.bin"))
        assert row is not None and bytes(row.data) == data
        assert row.media_type == "application/octet-stream"
