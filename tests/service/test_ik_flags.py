"""What the IK answer says besides the numbers: whether an `ok` pose's tensions lie within the
limits (decoupled statics bound the straight tensions, not the catenary's), and a surrogate's
sag clipped at zero for inextensible cables."""

from __future__ import annotations

import numpy as np
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.statics import inverse_kinematics
from tests.service.conftest import Team

# [1, 1, 1]: a cable's effector tension is 76.8 N under the 80 N limit, status ok (decoupled);
# [0, 0, 1]: every tension within; [3.9, 3.9, 0.05]: infeasible.
POSES = [[1.0, 1.0, 1.0], [0.0, 0.0, 1.0], [3.9, 3.9, 0.05]]


def test_tensions_within_limits_flags_the_decoupled_statics_effector_tension(
    client: TestClient, team: Team
) -> None:
    headers = team.headers("write")
    client.post("/api/v1/robots/presets/paper", headers=headers)
    for statics, expected in (("decoupled", [False, True, None]), ("coupled", [True, True, None])):
        body = client.post(
            "/api/v1/robots/paper/ik", headers=headers, json={"poses": POSES, "statics": statics}
        ).json()
        assert body["status"] == ["ok", "ok", "infeasible"]
        assert body["tensions_within_limits"] == expected, statics
        if statics == "decoupled":
            assert min(body["tension_effector"][0]) < 80.0
    only = client.post(
        "/api/v1/robots/paper/ik",
        headers=headers,
        json={"poses": POSES, "fields": ["tensions_within_limits"]},
    ).json()
    assert set(only) >= {"status", "tensions_within_limits"} and "cable_length" not in only
    core = inverse_kinematics(presets.paper(), np.array(POSES[:1]))
    assert core.tension_effector.min() < 80.0  # the core's numbers, unchanged
