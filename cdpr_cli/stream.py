"""``cdpr-sag stream``: poses from standard input, one per line, solved over one
``WS /api/v1/robots/{robot}/stream`` of a running service; each answer printed as it arrives.

A line is ``x y z`` (spaces or commas) or a JSON array: ``[x, y, z]``, or ``[[x, y, z], …]``
for several poses in one message. Blank lines and lines starting with ``#`` are skipped. Each
pose prints a line: its status and its cable lengths L0 in m (``--json``: each answer as the
service sent it). A bad line or an error answer is reported on standard error and the stream
goes on; the exit code is then 1.
"""

from __future__ import annotations

import json
import math
import sys
from typing import Annotated, Any

import typer

from cdpr_cli.client import DEFAULT_URL, ServiceOption, TokenOption


def parse_line(line: str) -> list[list[float]]:
    """The poses of one line (ValueError saying what is wrong)."""
    text = line.strip()
    if text.startswith("["):
        value = json.loads(text)
        poses = value if value and isinstance(value[0], list) else [value]
    else:
        poses = [[float(part) for part in text.replace(",", " ").split()]]
    for pose in poses:
        if (
            not isinstance(pose, list)
            or len(pose) != 3
            or not all(isinstance(v, int | float) and math.isfinite(v) for v in pose)
        ):
            raise ValueError(f"a pose is three finite numbers x y z, got {pose!r}")
    return [[float(v) for v in pose] for pose in poses]


def _ws_url(url: str | None, robot: str) -> str:
    base = (url or DEFAULT_URL).rstrip("/")
    scheme, _, rest = base.partition("://")
    ws = {"http": "ws", "https": "wss"}.get(scheme, scheme)
    return f"{ws}://{rest}/api/v1/robots/{robot}/stream"


def _problem_text(problem: dict[str, Any]) -> str:
    fields = ", ".join(error.get("field", "") for error in problem.get("errors") or [])
    text = f"{problem.get('title', 'error')}: {problem.get('detail', '')}"
    return f"{text} ({fields})" if fields else text


def _print_answer(answer: dict[str, Any]) -> None:
    lengths = answer.get("cable_length") or [None] * len(answer["status"])
    for status, row in zip(answer["status"], lengths, strict=True):
        cells = ["null" if v is None else repr(v) for v in (row or [])]
        typer.echo(" ".join([status, *cells]))


def stream(
    robot: Annotated[
        str, typer.Option("--robot", help="The robot: name, name@revision or id")
    ] = "paper",
    cable_model: Annotated[str | None, typer.Option(help="catenary, elastic or straight")] = None,
    tension_method: Annotated[str | None, typer.Option(help="lp or min_norm")] = None,
    statics: Annotated[str | None, typer.Option(help="decoupled or coupled")] = None,
    surrogate: Annotated[
        str | None, typer.Option(help="A registered sag model, e.g. paper-sag@production")
    ] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print each answer as the service sent it")
    ] = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Solve poses read from standard input (one per line) over one WebSocket stream to a
    running service; print each answer as it arrives."""
    from websockets.exceptions import ConnectionClosed, InvalidStatus
    from websockets.sync.client import connect

    methods: dict[str, Any] = {
        key: value
        for key, value in (
            ("cable_model", cable_model),
            ("tension_method", tension_method),
            ("statics", statics),
            ("surrogate", surrogate),
        )
        if value is not None
    }
    if not as_json:
        methods["fields"] = ["cable_length"]
    address = _ws_url(url, robot)
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    failed = False
    try:
        connection = connect(address, additional_headers=headers, compression=None)
    except InvalidStatus as refused:
        try:
            detail = _problem_text(json.loads(refused.response.body or b"{}"))
        except ValueError:
            detail = str(refused)
        hint = " (set CDPR_TOKEN or pass --token)" if refused.response.status_code == 401 else ""
        typer.echo(f"error: HTTP {refused.response.status_code} {detail}{hint}", err=True)
        raise typer.Exit(1) from None
    except OSError as error:
        typer.echo(
            f"error: cannot reach the service at {address} ({error}); is `cdpr-sag serve` "
            "running there? (--url, CDPR_URL)",
            err=True,
        )
        raise typer.Exit(3) from None
    with connection:
        for number, line in enumerate(sys.stdin, start=1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            try:
                poses = parse_line(line)
            except ValueError as error:
                typer.echo(f"error: line {number}: {error}", err=True)
                failed = True
                continue
            try:
                connection.send(json.dumps({"poses": poses, **methods}))
                text = connection.recv()
            except ConnectionClosed as closed:
                typer.echo(f"error: the service closed the stream ({closed})", err=True)
                raise typer.Exit(1) from None
            answer = json.loads(text)
            if not isinstance(answer.get("status"), list):  # a problem document
                typer.echo(f"error: line {number}: {_problem_text(answer)}", err=True)
                failed = True
                continue
            if as_json:
                typer.echo(text)
            else:
                _print_answer(answer)
    if failed:
        raise typer.Exit(1)
