"""Commands that talk to a running service over its HTTP API (httpx): generate a dataset,
train a model, follow and cancel jobs. The service is ``--url`` (or ``CDPR_URL``, default
http://127.0.0.1:8000); the token is ``CDPR_TOKEN`` (or ``--token``). ``robots.py`` and
``trajectories.py`` use the same helpers."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Annotated, Any

import httpx
import typer
from typer.core import TyperGroup

from cdpr.options import DEFAULT

DEFAULT_URL = "http://127.0.0.1:8000"
TERMINAL = ("succeeded", "failed", "cancelled")
ServiceOption = Annotated[
    str | None,
    typer.Option(
        "--url",
        envvar="CDPR_URL",
        show_envvar=True,
        help=f"The service's address (client commands default to {DEFAULT_URL})",
    ),
]
TokenOption = Annotated[
    str | None,
    typer.Option(
        "--token",
        envvar="CDPR_TOKEN",
        show_envvar=True,
        show_default=False,
        help="API token (what `cdpr-sag serve` prints: export CDPR_TOKEN=…)",
    ),
]
QuietOption = Annotated[
    bool, typer.Option("--quiet", "-q", help="Print only the id (for scripts: ID=$(cdpr-sag … -q))")
]
WaitOption = Annotated[
    bool, typer.Option("--wait", help="Follow the job until it ends; exit 1 unless it succeeded")
]
RobotOption = Annotated[
    str | None,
    typer.Option(
        "--robot", help="The robot on the service: its name (latest revision), name@revision or id"
    ),
]


def problem_text(status: int, problem: Any, fallback: str) -> str:
    """``HTTP 422 Invalid input: detail`` and one ``  field: message`` line per entry of the
    problem's ``errors``."""
    if not isinstance(problem, dict):
        problem = {}
    lines = [f"HTTP {status} {problem.get('title', 'error')}: {problem.get('detail', fallback)}"]
    for entry in problem.get("errors") or []:
        if isinstance(entry, dict) and entry.get("message"):
            field = entry.get("field")
            lines.append(f"  {field}: {entry['message']}" if field else f"  {entry['message']}")
    return "\n".join(lines)


class Service:
    """The ``/api/v1`` routes of one service; a problem answer ends the command with its
    detail (and the fields it names)."""

    def __init__(self, client: httpx.Client) -> None:
        self.client = client

    def call(self, method: str, path: str, **kwargs: Any) -> Any:
        """The JSON answer (None when it has no body)."""
        response = self.send(method, path, **kwargs)
        if not response.content:
            return None
        return response.json()

    def request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        """The answer, a problem too (the caller's to read); exit 3 if the service is not
        reachable."""
        try:
            return self.client.request(method, path, **kwargs)
        except httpx.HTTPError as error:
            typer.echo(
                f"error: cannot reach the service at {self.client.base_url} ({error}); "
                "is `cdpr-sag serve` running there? (--url, CDPR_URL)",
                err=True,
            )
            raise typer.Exit(3) from None

    def send(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        """The successful response as it came (a PNG, a JSON document, no body)."""
        response = self.request(method, path, **kwargs)
        if response.is_success:
            return response
        try:
            problem = response.json()
        except ValueError:
            problem = {}
        text = problem_text(response.status_code, problem, response.text)
        if response.status_code == 401:
            text += "\n(set CDPR_TOKEN to a token of the service, or pass --token)"
        typer.echo(f"error: {text}", err=True)
        raise typer.Exit(1)


def http_client(base_url: str, headers: dict[str, str]) -> httpx.Client:
    """The HTTP client of every command (tests put one on an in-process app here)."""
    return httpx.Client(base_url=base_url, headers=headers, timeout=60)


@contextmanager
def service_client(url: str | None, token: str | None) -> Iterator[Service]:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    base = (url or DEFAULT_URL).rstrip("/") + "/api/v1"
    with http_client(base, headers) as client:
        yield Service(client)


def _mm(value: Any) -> str:
    return "–" if not isinstance(value, int | float) else f"{1e3 * value:.3f} mm"


def describe(job: dict[str, Any]) -> str:
    """One line: id, kind, status, and what it is doing or made (RMSE in mm)."""
    progress = job.get("progress") or {}
    parts = [job["id"], job["kind"], job["status"]]
    if job["status"] == "queued" and job.get("depends_on"):
        parts.append(f"waits for job {job['depends_on']}")
    if progress.get("epochs"):
        parts.append(f"epoch {progress.get('epoch', 0)}/{progress['epochs']}")
        for split in ("train", "check"):
            if progress.get(f"{split}_rmse_mean") is not None:
                value = progress[f"{split}_rmse_mean"]
                shown = f"{value:.4g} (ln H)" if progress.get("rmse_unit") == "ln H" else _mm(value)
                parts.append(f"{split} RMSE {shown}")
    elif progress.get("points_total"):
        parts.append(f"{progress.get('points_done', 0)}/{progress['points_total']} points")
    elif isinstance(progress.get("fraction"), int | float) and job["status"] == "running":
        parts.append(f"{100 * progress['fraction']:.0f} %")
    result = job.get("result") or {}
    if result.get("scored") and result.get("version"):
        gate = result.get("gate") or {}
        verdict = "WORSE than straight cables" if gate.get("worse_than_straight") else "ok"
        parts.append(f"scored {result.get('name')} version {result['version']}: {verdict}")
    elif result.get("version"):
        parts.append(f"made {result['name']} version {result['version']}")
    elif result.get("dataset_id"):
        parts.append(f"made dataset {result['dataset_id']}")
    if job.get("error"):
        parts.append(f"error: {job['error']}")
    return " · ".join(str(part) for part in parts)


def follow(
    service: Service, job_id: str, *, interval: float = 1.0, quiet: bool = False
) -> dict[str, Any]:
    """Poll a job until it ends, printing a line when what it says changes; exit 1 unless it
    succeeded."""
    last = ""
    while True:
        job = dict(service.call("GET", f"/jobs/{job_id}"))
        line = describe(job)
        if line != last and not quiet:
            typer.echo(line, err=True)
        last = line
        if job["status"] in TERMINAL:
            break
        time.sleep(interval)
    if job["status"] != "succeeded":
        typer.echo(
            f"job {job['id']} {job['status']}" + (f": {job['error']}" if job.get("error") else ""),
            err=True,
        )
        raise typer.Exit(1)
    return job


def dataset(
    robot_argument: Annotated[
        str,
        typer.Argument(metavar="[ROBOT]", help="Robot: id, name or name@revision (or --robot)"),
    ] = "paper",
    robot_option: RobotOption = None,
    n_train: Annotated[int, typer.Option(help="Training points")] = 3998,
    n_check: Annotated[int, typer.Option(help="Checking points")] = 1001,
    sampling: Annotated[str, typer.Option(help="uniform, sobol or grid")] = "uniform",
    seed: Annotated[int | None, typer.Option(help="Seed (default: drawn by the server)")] = None,
    cable_model: Annotated[str, typer.Option(help="straight or catenary")] = DEFAULT.cable_model,
    tension_method: Annotated[
        str, typer.Option(help="lp, min_norm or closed_form")
    ] = DEFAULT.tension_method,
    statics: Annotated[
        str | None,
        typer.Option(
            help="decoupled or coupled (default: the robot revision's default statics, see its "
            "physics report)"
        ),
    ] = None,
    name: Annotated[
        str | None, typer.Option(help="Default: made of the sampling, method, counts and seed")
    ] = None,
    wait: WaitOption = False,
    quiet: QuietOption = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Generate a training dataset on the service (a job); prints its id."""
    robot = robot_option or robot_argument
    body: dict[str, Any] = {
        "n_train": n_train,
        "n_check": n_check,
        "sampling": sampling,
        "cable_model": cable_model,
        "tension_method": tension_method,
    }
    if statics is not None:
        body["statics"] = statics
    if seed is not None:
        body["seed"] = seed
    if name is not None:
        body["name"] = name
    with service_client(url, token) as service:
        submitted = service.call("POST", f"/robots/{robot}/datasets", json=body)
        if not quiet:
            typer.echo(f"dataset {submitted['dataset_id']} (job {submitted['job_id']})", err=True)
        if wait:
            follow(service, submitted["job_id"], quiet=quiet)
    typer.echo(submitted["dataset_id"])


def train(
    name: Annotated[str, typer.Argument(help="Model name (the next version of it)")],
    dataset_id: Annotated[
        str,
        typer.Option(
            "--dataset", help="Dataset id (ready, or still being generated: the training waits)"
        ),
    ],
    robot: Annotated[
        str, typer.Option("--robot", help="Robot on the service: id, name or name@revision")
    ] = "paper",
    mfs_per_input: Annotated[int, typer.Option("--mfs", help="Membership functions per input")] = 3,
    mf_type: Annotated[str, typer.Option(help="gbell, gauss or gauss2")] = "gbell",
    method: Annotated[str, typer.Option(help="lm, hybrid or backprop")] = "lm",
    epochs: Annotated[int, typer.Option(help="Epochs")] = 20,
    description: Annotated[str, typer.Option(help="What the version is for")] = "",
    wait: WaitOption = False,
    quiet: QuietOption = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Train the next version of a model on the service (a job); prints the job id, or with
    --wait the version once it is registered."""
    body = {
        "name": name,
        "robot_id": robot,
        "dataset_id": dataset_id,
        "anfis": {
            "mfs_per_input": mfs_per_input,
            "mf_type": mf_type,
            "method": method,
            "epochs": epochs,
        },
        "description": description,
    }
    with service_client(url, token) as service:
        submitted = service.call("POST", "/models", json=body)
        if not quiet:
            waits = (
                f", waiting for dataset job {submitted['waits_for']}"
                if submitted.get("waits_for")
                else ""
            )
            typer.echo(f"training job {submitted['job_id']}{waits}", err=True)
        if not wait:
            typer.echo(submitted["job_id"])
            return
        job = follow(service, submitted["job_id"], quiet=quiet)
    typer.echo(f"{job['result']['name']}/{job['result']['version']}")


class _JobsGroup(TyperGroup):
    """``jobs [ID]`` shows (or lists) as before; ``jobs cancel ID`` and ``jobs show ID`` are
    subcommands: anything else first is read as ``show``'s."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        if not args or (args[0] not in self.commands and args[0] not in ("--help", "-h")):
            args = ["show", *args]
        return list(super().parse_args(ctx, args))


jobs_app = typer.Typer(
    cls=_JobsGroup,
    help="The team's jobs: `jobs` lists them, `jobs ID` shows one, `jobs cancel ID` cancels it.",
    rich_markup_mode=None,
)


@jobs_app.command("show")
def jobs(
    job_id: Annotated[
        str | None,
        typer.Argument(
            help="One job (its id or a unique prefix of 8+ characters); default: list them"
        ),
    ] = None,
    status: Annotated[str | None, typer.Option(help="Only jobs in this status")] = None,
    kind: Annotated[str | None, typer.Option(help="Only jobs of this kind")] = None,
    limit: Annotated[int, typer.Option(min=1, max=500, help="At most this many")] = 20,
    wait: Annotated[
        bool,
        typer.Option(
            "--wait", help="With JOB_ID: follow it until it ends; exit 1 unless it succeeded"
        ),
    ] = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """The team's jobs, newest first, or one job (RMSE in mm)."""
    with service_client(url, token) as service:
        if job_id is None:
            query = {
                key: value
                for key, value in {"status": status, "kind": kind, "limit": limit}.items()
                if value
            }
            page = service.call("GET", "/jobs", params=query)
            for job in page["items"]:
                typer.echo(describe(job))
            typer.echo(f"{len(page['items'])} of {page['total']} job(s)", err=True)
            return
        if wait:
            follow(service, job_id)
        typer.echo(describe(service.call("GET", f"/jobs/{job_id}")))


@jobs_app.command("cancel")
def jobs_cancel(
    job_id: Annotated[str, typer.Argument(help="The job (its id or a unique prefix)")],
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Cancel a job: a queued one at once, a running one at its next check (training: the next
    epoch); prints its line. A job that already ended is a 409 (exit 1)."""
    with service_client(url, token) as service:
        job = service.call("POST", f"/jobs/{job_id}/cancel")
    typer.echo(describe(job))
    if job["status"] == "running":
        typer.echo("it stops at its next check (`cdpr-sag jobs ID` shows when)", err=True)
