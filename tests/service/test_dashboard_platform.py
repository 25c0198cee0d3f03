"""The dashboard's platform drawing (format.js, run by node): the attachment points at a
6-number pose are the service's B_i = p + R b_i (scipy's rotation), the outline is their
convex hull, and waypoints of 3 or 6 numbers are read where the page takes platform poses."""

from __future__ import annotations

import json
import shutil
import subprocess
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from cdpr import presets

pytestmark = pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")


def _run(tmp_path: Path, script: str) -> Any:
    source = resources.files("service.dashboard").joinpath("static", "format.js").read_text()
    (tmp_path / "format.mjs").write_text(source)
    (tmp_path / "run.mjs").write_text(
        'import * as f from "./format.mjs";\n' + f"console.log(JSON.stringify({script}));\n"
    )
    done = subprocess.run(
        ["node", str(tmp_path / "run.mjs")], capture_output=True, text=True, timeout=60, check=True
    )
    return json.loads(done.stdout)


def test_attachment_points_at_a_pose_are_the_services(tmp_path: Path) -> None:
    platform = presets.get("cogiro").platform
    assert platform is not None
    pose = [1.0, -0.5, 2.5, 0.05, -0.03, 0.2]
    got = _run(tmp_path, f"f.platformPoints({json.dumps(platform.to_dict())}, {pose})")
    R = Rotation.from_euler("xyz", pose[3:]).as_matrix()
    expected = np.asarray(pose[:3]) + platform.attachments @ R.T
    assert_allclose(got["attachments"], expected, rtol=0, atol=1e-12)
    assert_allclose(got["center"], pose[:3] + R @ platform.center_of_mass, rtol=0, atol=1e-12)
    level = _run(tmp_path, f"f.platformPoints({json.dumps(platform.to_dict())}, [1, 2, 3])")
    assert_allclose(
        level["attachments"], np.add([1, 2, 3], platform.attachments), rtol=0, atol=1e-15
    )


def test_outline_is_the_convex_hull(tmp_path: Path) -> None:
    points = np.random.default_rng(3).normal(size=(40, 2))
    got = np.array(_run(tmp_path, f"f.hull({json.dumps(points.tolist())})"))
    expected = points[ConvexHull(points).vertices]  # counter-clockwise
    assert len(got) == len(expected)
    start = int(np.argmin(np.linalg.norm(expected - got[0], axis=1)))
    assert_allclose(got, np.roll(expected, -start, axis=0), rtol=0, atol=0)


def test_poses_of_3_or_6_numbers(tmp_path: Path) -> None:
    both = _run(tmp_path, 'f.parsePoints("0, 0, 2\\n1 -0.5 2.5 0.05 -0.03 0.2", [3, 6])')
    assert both == {"points": [[0, 0, 2], [1, -0.5, 2.5, 0.05, -0.03, 0.2]]}
    three = _run(tmp_path, 'f.parsePoints("1 -0.5 2.5 0.05 -0.03 0.2")')
    assert three == {"error": "line 1: three numbers x, y, z, got “1 -0.5 2.5 0.05 -0.03 0.2”"}
    four = _run(tmp_path, 'f.parsePoints("0 0 1 0", [3, 6])')
    assert "six x, y, z, roll, pitch, yaw" in four["error"]
