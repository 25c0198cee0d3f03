"""The CLI's client commands against a running service: a dataset and a training that waits
for it, followed with --wait; the jobs list; and the errors a user meets (no token, no
service, a failed job)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable

import pytest

from tests.e2e.harness import Stack, free_port

pytestmark = [pytest.mark.e2e, pytest.mark.parametrize("stack_env", ["sqlite"], indirect=True)]


def cli(
    stack: Stack | None, *args: str, token: str | None = None, url: str | None = None
) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("CDPR_")}
    if stack is not None:
        env["CDPR_URL"] = stack.base_url
        env["CDPR_TOKEN"] = stack.token if token is None else token
    if url is not None:
        env["CDPR_URL"] = url
    return subprocess.run(
        [sys.executable, "-m", "cdpr_cli", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )


def test_dataset_train_and_jobs_from_the_command_line(make_stack: Callable[..., Stack]) -> None:
    stack = make_stack(workers=1)
    made = cli(
        stack,
        "dataset",
        "paper",
        "--n-train",
        "200",
        "--n-check",
        "40",
        "--seed",
        "3",
        "--tension-method",
        "min_norm",
        "-q",
    )
    assert made.returncode == 0, made.stderr
    dataset_id = made.stdout.strip()
    assert len(dataset_id) == 36 and made.stderr == ""
    # Submitted at once, while the dataset is still being generated: it waits, then trains.
    trained = cli(
        stack, "train", "cli-sag", "--dataset", dataset_id, "--mfs", "2", "--epochs", "3", "--wait"
    )
    assert trained.returncode == 0, trained.stderr
    assert trained.stdout.strip() == "cli-sag/1"
    # The default model learns ln H per cable: its training RMSE is in ln H, said so.
    assert "train RMSE" in trained.stderr and "(ln H)" in trained.stderr
    version = stack.call("GET", "/api/v1/models/cli-sag/versions/1").json()
    assert version["physics"]["tension_method"] == "min_norm"
    listed = cli(stack, "jobs", "--kind", "training")
    assert listed.returncode == 0 and "made cli-sag version 1" in listed.stdout
    job_id = listed.stdout.split(" · ")[0]
    one = cli(stack, "jobs", job_id[:8])  # a prefix, as the dashboard shows
    assert one.returncode == 0 and one.stdout.startswith(job_id)
    # A training whose dataset fails (no feasible pose above the anchors): --wait exits 1,
    # naming the dataset's job and saying it failed. The dataset job may fail before the
    # training is submitted (then the submission is refused: "its job … failed") or after (the
    # training waited for it: "the dataset job … it waited for failed"); both are asserted.
    doomed = stack.call(
        "POST",
        "/api/v1/robots/paper/datasets",
        expect=202,
        json={"n_train": 50, "workspace_box": {"min": [-1, -1, 4.5], "max": [1, 1, 5]}},
    ).json()
    failed = cli(stack, "train", "cli-sag", "--dataset", doomed["dataset_id"], "--wait")
    assert failed.returncode == 1, failed.stderr
    job = doomed["job_id"]
    assert (
        f"the dataset job {job} it waited for failed" in failed.stderr
        or f"will never be ready: its job {job} failed" in failed.stderr
    ), failed.stderr


def test_the_errors_a_user_meets(make_stack: Callable[..., Stack]) -> None:
    stack = make_stack(workers=0)
    unauthorised = cli(stack, "jobs", token="cdpr_not-a-token-of-this-service-0000000")
    assert unauthorised.returncode == 1
    assert "HTTP 401" in unauthorised.stderr and "CDPR_TOKEN" in unauthorised.stderr
    nowhere = cli(None, "jobs", url=f"http://127.0.0.1:{free_port()}")
    assert nowhere.returncode == 3 and "is `cdpr-sag serve` running" in nowhere.stderr
    missing = cli(stack, "jobs", "00000000")
    assert missing.returncode == 1 and "HTTP 404" in missing.stderr
