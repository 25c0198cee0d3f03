"""``cdpr-sag models …``: the model registry over HTTP — list, show, compare (ranked by the
positioning error at the end effector, within one physics), alias (``--force`` past the gate),
export and import. The service is ``--url`` (``CDPR_URL``), the token ``CDPR_TOKEN``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import httpx
import typer

from cdpr_cli import client
from cdpr_cli.client import ServiceOption, TokenOption

models_app = typer.Typer(
    help="The model registry: list, show, compare, score, alias, export, import (over HTTP).",
    no_args_is_help=True,
    rich_markup_mode=None,
)


def mm(value: Any) -> str:
    return "–" if not isinstance(value, int | float) else f"{1e3 * value:.2f}"


def physics_text(physics: dict[str, Any] | None) -> str:
    known = physics or {}
    return "/".join(
        str(known.get(key) or "?") for key in ("cable_model", "tension_method", "statics")
    )


def gate_text(gate: dict[str, Any] | None) -> str:
    if gate is None:
        return "not scored yet"
    if gate.get("worse_than_straight"):
        return f"WORSE than straight cables ({gate['by']} on {gate['on']})"
    return "no worse than straight cables"


def score_lines(score: dict[str, Any] | None) -> list[str]:
    """The positioning error, mm: per place (poses, paths) max and p99 of the surrogate,
    straight cables and the exact model."""
    if not score:
        return ["  positioning error: not measured (registered before scores existed)"]
    if score.get("status") != "scored":
        return [f"  positioning error: pending (scoring job {score.get('job_id')})"]
    exact = score.get("exact") or {}
    lines = [
        f"  positioning error at the effector [mm] (exact: {physics_text(exact)}; poses: "
        f"{score.get('poses_source')})",
        f"    {'where':<14}{'surrogate max/p99':>20}{'straight max/p99':>20}"
        f"{'exact max/p99':>18}{'worse pts':>11}",
    ]
    places = [("poses", score["poses"]), *(score.get("paths") or {}).items()]
    for where, errors in places:
        cells = [
            f"{mm(errors[name]['max'])}/{mm(errors[name]['p99'])}"
            for name in ("surrogate", "straight", "exact")
        ]
        share = errors.get("worse_than_straight_fraction")
        worse = "–" if share is None else f"{100 * share:.1f} %"
        lines.append(f"    {where:<14}{cells[0]:>20}{cells[1]:>20}{cells[2]:>18}{worse:>11}")
    return lines


@models_app.command("list")
def list_models(
    robot: Annotated[str | None, typer.Option(help="Only models of this robot name")] = None,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """The team's models: name, robot, latest version, aliases (forced ones marked !)."""
    params = {"robot_name": robot} if robot else {}
    with client.service_client(url, token) as service:
        page = service.call("GET", "/models", params={**params, "limit": 500})
    for model in page["items"]:
        forced = model.get("forced_aliases") or {}
        aliases = ", ".join(
            f"{alias}→{version}" + ("!" if alias in forced else "")
            for alias, version in model["aliases"].items()
        )
        typer.echo(
            f"{model['name']:<24} robot {model['robot_name']:<16} latest "
            f"{model['latest_version'] or '–'!s:<4} versions {model['n_versions']:<4} "
            f"{aliases or 'no alias'}"
        )
    typer.echo(f"{len(page['items'])} of {page['total']} model(s)", err=True)


@models_app.command("show")
def show(
    name: Annotated[str, typer.Argument(help="Model name")],
    version: Annotated[
        int | None, typer.Argument(help="A version (default: every version)")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the API's JSON")] = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """A model's versions, or one version: physics, score at the effector, gate."""
    with client.service_client(url, token) as service:
        if version is not None:
            found = [service.call("GET", f"/models/{name}/versions/{version}")]
        else:
            model = service.call("GET", f"/models/{name}")
            found = service.call("GET", f"/models/{name}/versions", params={"limit": 500})["items"]
            if not as_json:
                typer.echo(
                    f"{model['name']} (robot {model['robot_name']}): aliases {model['aliases']}"
                )
                for alias, record in (model.get("forced_aliases") or {}).items():
                    typer.echo(
                        f"  {alias} forced to version {record['version']} at {record['at']} "
                        f"by key {record['by']}: {', '.join(record['reasons'])}"
                    )
    if as_json:
        typer.echo(json.dumps(found[0] if version is not None else found))
        return
    for row in found:
        aliases = f" [{', '.join(row['aliases'])}]" if row.get("aliases") else ""
        typer.echo(
            f"version {row['version']}{aliases} · {row['source']} · physics "
            f"{physics_text(row.get('physics'))} · {gate_text(row.get('gate'))}"
        )
        for line in score_lines((row.get("metrics") or {}).get("position_error")):
            typer.echo(line)


@models_app.command("compare")
def compare(
    name: Annotated[str, typer.Argument(help="Model name")],
    versions: Annotated[str, typer.Argument(help="2 to 10 versions, comma-separated: 1,2,3")],
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Versions side by side, ranked by the positioning error at the effector (surrogate p99,
    then max) among versions of the same physics; * marks the best of each physics."""
    with client.service_client(url, token) as service:
        data = service.call("GET", f"/models/{name}/compare", params={"versions": versions})
    typer.echo(
        f"{'':2}{'version':<8}{'physics':<28}{'rank':>5}{'surrogate p99/max':>20}"
        f"{'straight p99/max':>19}{'exact p99/max':>16}  gate   [mm]"
    )
    order = sorted(
        range(len(data["versions"])),
        key=lambda i: (data["physics_key"][i], data["rank"][i] is None, data["rank"][i] or 0),
    )
    for i in order:
        score = data["position_error"][i] or {}
        poses = score.get("poses") if score.get("status") == "scored" else None

        def cell(model: str, poses: dict[str, Any] | None = poses) -> str:
            if poses is None:
                return "–"
            return f"{mm(poses[model]['p99'])}/{mm(poses[model]['max'])}"

        gate = data["gate"][i]
        verdict = "–" if gate is None else ("WORSE" if gate["worse_than_straight"] else "ok")
        rank = data["rank"][i]
        typer.echo(
            f"{'* ' if data['best'][i] else '  '}{data['versions'][i]:<8}"
            f"{data['physics_key'][i]:<28}{'–' if rank is None else rank!s:>5}"
            f"{cell('surrogate'):>20}{cell('straight'):>19}{cell('exact'):>16}  {verdict}"
        )


@models_app.command("alias")
def alias(
    name: Annotated[str, typer.Argument(help="Model name")],
    alias_name: Annotated[str, typer.Argument(metavar="ALIAS", help="e.g. production")],
    version: Annotated[int, typer.Argument(help="The version it points at from now on")],
    force: Annotated[
        bool,
        typer.Option(
            "--force",
            help="Move it even to a version worse than straight cables at the effector, or "
            "to another physics (the move is recorded)",
        ),
    ] = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Point an alias at a version; refused (exit 1) where the gate says why, unless --force."""
    with client.service_client(url, token) as service:
        response = service.request(
            "PUT",
            f"/models/{name}/aliases/{alias_name}",
            json={"version": version, "force": force},
        )
    if response.status_code == 409 and (response.json().get("errors") or []):
        for entry in response.json()["errors"]:
            typer.echo(f"refused: {entry['message']}", err=True)
        typer.echo("run it again with --force to move it anyway (the move is recorded)", err=True)
        raise typer.Exit(1)
    moved = answer(response)
    before = moved["previous_version"]
    forced = moved.get("forced")
    typer.echo(
        f"{name}@{alias_name} → version {moved['version']}"
        + ("" if before is None else f" (was {before})")
        + ("" if forced is None else " · forced: " + ", ".join(forced["reasons"]))
    )
    if not moved.get("scored"):
        typer.echo(f"note: version {moved['version']} is not scored at the effector yet", err=True)


@models_app.command("score")
def score(
    name: Annotated[str, typer.Argument(help="Model name")],
    version: Annotated[int, typer.Argument(help="The version to score")],
    force: Annotated[
        bool, typer.Option("--force", help="Score it again though it is scored already")
    ] = False,
    wait: client.WaitOption = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Score a version at the end effector (e.g. one registered before scores existed) by a
    scoring job; prints the job's id, or with --wait the score and the gate."""
    with client.service_client(url, token) as service:
        response = service.request(
            "POST", f"/models/{name}/versions/{version}/score", json={"force": force}
        )
        submitted = answer(response)
        typer.echo(f"scoring job {submitted['job_id']}", err=True)
        if not wait:
            typer.echo(submitted["job_id"])
            return
        client.follow(service, submitted["job_id"], quiet=True)
        row = service.call("GET", f"/models/{name}/versions/{version}")
    typer.echo(f"version {row['version']} · {gate_text(row.get('gate'))}")
    for line in score_lines((row.get("metrics") or {}).get("position_error")):
        typer.echo(line)


def answer(response: httpx.Response) -> Any:
    """The JSON of a success; else the problem's title and detail, exit 1."""
    if response.is_success:
        return response.json()
    try:
        problem = response.json()
    except ValueError:
        problem = {}
    typer.echo(
        f"error: HTTP {response.status_code} {problem.get('title', 'error')}: "
        f"{problem.get('detail', response.text)}",
        err=True,
    )
    raise typer.Exit(1)


@models_app.command("export")
def export(
    name: Annotated[str, typer.Argument(help="Model name")],
    version: Annotated[int, typer.Argument(help="The version")],
    output: Annotated[
        Path | None,
        typer.Option(
            "--output", "-o", help="File to write (default: NAME-vVERSION.json / -fis.zip)"
        ),
    ] = None,
    fis: Annotated[
        bool, typer.Option("--fis", help="A zip of MATLAB .fis files, not JSON")
    ] = False,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Download a version: JSON (with its physics: `cdpr-sag ik --surrogate FILE` solves with
    it) or --fis (a zip of one .fis file per cable)."""
    target = output or Path(f"{name}-v{version}" + ("-fis.zip" if fis else ".json"))
    with client.service_client(url, token) as service:
        path = f"/models/{name}/versions/{version}/export"
        response = service.request("GET", path, params={"format": "fis" if fis else "json"})
    if not response.is_success:
        answer(response)  # prints the problem, exit 1
    target.write_bytes(response.content)
    typer.echo(str(target))


@models_app.command("import")
def import_files(
    name: Annotated[str, typer.Argument(help="Model name (the next version of it)")],
    files: Annotated[
        list[Path],
        typer.Argument(help=".fis files (one per cable) or zips", exists=True, dir_okay=False),
    ],
    robot: Annotated[str, typer.Option(help="Robot: id, name or name@revision")] = "paper",
    dataset_id: Annotated[
        str | None, typer.Option("--dataset", help="A dataset of the robot: metrics and physics")
    ] = None,
    description: Annotated[str, typer.Option(help="What the version is for")] = "",
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Register .fis files as the next version; prints it with its score at the effector."""
    data = {"robot_id": robot, "description": description}
    if dataset_id:
        data["dataset_id"] = dataset_id
    uploads = [("files", (path.name, path.read_bytes())) for path in files]
    with client.service_client(url, token) as service:
        row = service.call("POST", f"/models/{name}/versions/import", files=uploads, data=data)
    typer.echo(
        f"{name}/{row['version']} · imported · physics {physics_text(row.get('physics'))} · "
        f"{gate_text(row.get('gate'))}"
    )
    for line in score_lines((row.get("metrics") or {}).get("position_error")):
        typer.echo(line)
