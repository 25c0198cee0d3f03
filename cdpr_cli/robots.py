"""``cdpr-sag robots``: the team's robots on a running service (create from a JSON file or a
preset, list, show, archive), over its HTTP API with the helpers of ``client.py``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from cdpr_cli.client import QuietOption, ServiceOption, TokenOption, service_client

app = typer.Typer(
    help="Robots on the service: create (from a JSON file or a preset), list, show, archive.",
    no_args_is_help=True,
    rich_markup_mode=None,
)
NameArgument = Annotated[
    str,
    typer.Argument(metavar="NAME", help="The robot: name (latest revision), name@revision or id"),
]


def read_robot_file(
    path: Path,
    *,
    option: str = "--file",
    what: str = "the robot: name, anchors, cable, tension_limits, end_effector_mass, …",
) -> dict[str, Any]:
    """The JSON body of ``POST /robots`` (or another object, ``what``) from ``path``; a clear
    message (exit 2) naming ``option`` when the file cannot be read or is not a JSON object."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as error:
        raise typer.BadParameter(
            f"cannot read {path}: {error.strerror}", param_hint=option
        ) from None
    try:
        body = json.loads(text)
    except ValueError as error:
        raise typer.BadParameter(f"{path} is not JSON: {error}", param_hint=option) from None
    if not isinstance(body, dict):
        raise typer.BadParameter(f"{path} must hold one JSON object ({what})", param_hint=option)
    return body


def warning_lines(robot: dict[str, Any]) -> list[str]:
    """The robot's plausibility ``warnings`` as lines (entries are text or objects with a
    ``message`` and the ``field`` they concern)."""
    lines = []
    for entry in robot.get("warnings") or []:
        if isinstance(entry, dict):
            field = entry.get("field")
            message = entry.get("message") or entry.get("detail") or json.dumps(entry)
            lines.append(f"warning: {field}: {message}" if field else f"warning: {message}")
        else:
            lines.append(f"warning: {entry}")
    return lines


def _describe(robot: dict[str, Any]) -> list[str]:
    cable = robot["cable"]
    box = robot.get("workspace_box")
    stiffness = cable.get("axial_stiffness")
    lines = [
        f"robot {robot['name']} revision {robot['revision']}  (id {robot['id']})"
        + ("  ARCHIVED" if robot.get("archived_at") else ""),
        f"  cables:          {len(robot['anchors'])}, rho = {cable['linear_density']:g} kg/m, "
        + ("inextensible" if stiffness is None else f"EA = {stiffness:g} N"),
        f"  tension limits:  {robot['tension_limits'][0]:g} – {robot['tension_limits'][1]:g} N",
        f"  effector mass:   {robot['end_effector_mass']:g} kg",
        "  workspace box:   "
        + ("not set" if not box else f"{_point(box['min'])} – {_point(box['max'])} m"),
        "  floor:           "
        + ("not set" if robot.get("floor") is None else f"z = {robot['floor']:g} m"),
    ]
    platform = robot.get("platform")
    if platform:
        lines.append(
            "  platform:        rigid (poses x, y, z, roll, pitch, yaw), centre of mass "
            f"{_point(platform['center_of_mass'])} m"
        )
        lines.append("  anchors (m)                   attachments (m, platform frame):")
        lines += [
            f"    {index + 1:3d}  {_point(point):24}  {_point(attached)}"
            for index, (point, attached) in enumerate(
                zip(robot["anchors"], platform["attachments"], strict=True)
            )
        ]
        return lines
    lines.append("  anchors (m):")
    lines += [
        f"    {index + 1:3d}  {_point(point)}" for index, point in enumerate(robot["anchors"])
    ]
    return lines


def _point(values: list[float]) -> str:
    return "(" + ", ".join(f"{value:g}" for value in values) + ")"


@app.command("create")
def create(
    file: Annotated[
        Path | None,
        typer.Option(
            "--file",
            "-f",
            help="The robot as JSON (the body of POST /api/v1/robots)",
            dir_okay=False,
        ),
    ] = None,
    preset: Annotated[
        str | None,
        typer.Option(help="Instead of --file: a preset (paper, paper-elastic, cogiro)"),
    ] = None,
    platform: Annotated[
        Path | None,
        typer.Option(
            help='With --file: a rigid platform as JSON, {"attachments": m x 3, '
            '"center_of_mass": 3} (m, platform frame), set as the robot\'s `platform`',
            dir_okay=False,
        ),
    ] = None,
    name: Annotated[
        str | None, typer.Option(help="Store under this name (instead of the file's or preset's)")
    ] = None,
    floor: Annotated[
        float | None,
        typer.Option(
            help="With --file: the world z of the ground, m, below every anchor (instead of "
            "the file's `floor`; unset: min(0, lowest anchor, box bottom))"
        ),
    ] = None,
    quiet: QuietOption = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Register a robot (an existing name gets its next revision); prints name@revision, and
    the service's warnings about it on standard error."""
    if (file is None) == (preset is None):
        raise typer.BadParameter("give --file robot.json or --preset NAME", param_hint="--file")
    if platform is not None and file is None:
        raise typer.BadParameter("--platform goes with --file", param_hint="--platform")
    if floor is not None and file is None:
        raise typer.BadParameter(
            "--floor goes with --file (a preset has none)", param_hint="--floor"
        )
    with service_client(url, token) as service:
        if file is not None:
            body = read_robot_file(file)
            if name is not None:
                body["name"] = name
            if platform is not None:
                body["platform"] = read_robot_file(
                    platform, option="--platform", what="attachments, center_of_mass"
                )
            if floor is not None:
                body["floor"] = floor
            robot = service.call("POST", "/robots", json=body)
        else:
            params = {"name": name} if name is not None else {}
            robot = service.call("POST", f"/robots/presets/{preset}", params=params)
    if not quiet:
        for line in warning_lines(robot):
            typer.echo(line, err=True)
        typer.echo(
            f"robot {robot['name']} revision {robot['revision']} registered (id {robot['id']})",
            err=True,
        )
    typer.echo(robot["id"] if quiet else f"{robot['name']}@{robot['revision']}")


@app.command("list")
def list_robots(
    archived: Annotated[
        bool, typer.Option("--archived", help="Include archived robots (marked)")
    ] = False,
    revisions: Annotated[
        str | None, typer.Option(help="Every revision of this name instead")
    ] = None,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """The team's robots (latest revision of each name), one a line."""
    params: dict[str, Any] = {"limit": 500}
    if archived:
        params["archived"] = "true"
    if revisions is not None:
        params["name"] = revisions
    with service_client(url, token) as service:
        page = service.call("GET", "/robots", params=params)
    for robot in page["items"]:
        box = robot.get("workspace_box")
        typer.echo(
            f"{robot['name']:24} rev {robot['revision']:<3} {len(robot['anchors'])} cables  "
            + ("platform  " if robot.get("platform") else "")
            + (f"box {_point(box['min'])} – {_point(box['max'])} m" if box else "no box")
            + f"  {robot['id']}"
            + ("  archived" if robot.get("archived_at") else "")
        )
    typer.echo(f"{len(page['items'])} of {page['total']} robot(s)", err=True)


@app.command("show")
def show(
    robot: NameArgument,
    as_json: Annotated[bool, typer.Option("--json", help="Print the API's JSON")] = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """One robot's configuration (and its warnings)."""
    with service_client(url, token) as service:
        found = service.call("GET", f"/robots/{robot}")
    if as_json:
        typer.echo(json.dumps(found, indent=2))
        return
    typer.echo("\n".join(_describe(found) + warning_lines(found)))


@app.command("archive")
def archive(
    robot: NameArgument,
    yes: Annotated[bool, typer.Option("--yes", "-y", help="Do not ask to confirm")] = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Archive a robot (DELETE /robots/NAME): hidden from lists (`robots list --archived`
    shows it); what the service says happens to its models and datasets is printed."""
    if not yes:
        typer.confirm(f"Archive robot {robot}?", abort=True, err=True)
    with service_client(url, token) as service:
        answer = service.call("DELETE", f"/robots/{robot}")
    name = answer.get("name", robot) if isinstance(answer, dict) else robot
    typer.echo(f"archived robot {name}")
    typer.echo(
        "  hidden from `robots list` (--archived shows it); new ik, fk, datasets, trainings "
        "and paths on it are refused (409); its datasets and models stay listed and "
        "downloadable",
        err=True,
    )
