"""``cdpr-sag trajectories evaluate``: a path (a closed curve, or waypoints from a CSV file:
x, y, z, or a platform robot's x, y, z, roll, pitch, yaw) evaluated node by node on a running
service's robot, optionally against a surrogate and with
the positioning error of the cable models; a summary printed, a CSV of the nodes or a PNG plot
written."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Annotated, Any

import typer

from cdpr_cli.client import RobotOption, ServiceOption, TokenOption, service_client
from cdpr_cli.options import CableModelOption, StaticsOption, TensionMethodOption
from cdpr_cli.solve import write_table

app = typer.Typer(
    help="Trajectories on the service: evaluate a path node by node (CSV or PNG out).",
    no_args_is_help=True,
    rich_markup_mode=None,
)
# The seed's closed curve (eq. 7): the service's defaults for an ellipse.
SEED_CENTER = (0.0, 0.0, 1.0)
SEED_RADII = (2.8, 1.5)
PER_CABLE = ("cable_length", "sag_length", "tension_effector", "sag_predicted")
POSITION = ("x", "y", "z")
ORIENTATION = ("roll", "pitch", "yaw")


def numbers(text: str, count: int, option: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise typer.BadParameter(
            f"{count} numbers separated by commas, got {text!r}", param_hint=option
        )
    return values


def read_waypoints_csv(path: Path) -> list[list[float]]:
    """Rows ``x,y,z`` or a platform robot's ``x,y,z,roll,pitch,yaw`` (m, rad). A header naming
    x, y and z (and roll, pitch, yaw) picks those columns, other columns ignored; without one,
    every row is 3 or 6 numbers, all alike."""
    rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8-sig"))))
    rows = [row for row in rows if any(cell.strip() for cell in row)]
    if not rows:
        raise typer.BadParameter(f"{path} holds no waypoint", param_hint="--waypoints")
    header = [cell.strip().lower() for cell in rows[0]]
    columns: list[int] | None = None
    start = 0
    if set(POSITION) <= set(header):
        names = POSITION + (ORIENTATION if set(ORIENTATION) <= set(header) else ())
        columns, start = [header.index(name) for name in names], 1
    points: list[list[float]] = []
    for number, row in enumerate(rows[start:], start=start + 1):
        cells = row if columns is None else [row[i] if i < len(row) else "" for i in columns]
        where = f"{path}, line {number}"
        if columns is not None:
            count = len(columns)
        else:  # 3 or 6 numbers; another count is refused as not the 3 of a position
            count = len(cells) if len(cells) in (3, 6) else 3
        values = numbers(",".join(cell.strip() for cell in cells), count, where)
        if points and len(values) != len(points[0]):
            raise typer.BadParameter(
                f"{len(values)} numbers; the first waypoint has {len(points[0])}",
                param_hint=where,
            )
        points.append(values)
    return points


def closed_curve_in(box: dict[str, list[float]] | None) -> tuple[list[float], list[float]]:
    """The seed's curve if it fits the robot's workspace box (or there is none), else one
    centred in the box, at its mid height, with radii 35 % of the box's extent (as the
    dashboard's defaults)."""
    if box is None:
        return list(SEED_CENTER), list(SEED_RADII)
    low, high = box["min"], box["max"]
    x, y, z = SEED_CENTER
    a, b = SEED_RADII
    if low[0] <= x - a and x + a <= high[0] and low[1] <= y - b and y + b <= high[1]:
        if low[2] <= z <= high[2]:
            return list(SEED_CENTER), list(SEED_RADII)
    center = [(low[i] + high[i]) / 2 for i in range(3)]
    radii = [0.35 * (high[i] - low[i]) for i in range(2)]
    return center, radii


def _mm(value: Any) -> str:
    return "–" if not isinstance(value, int | float) else f"{1e3 * value:.3f} mm"


def summary_lines(answer: dict[str, Any]) -> list[str]:
    summary = answer.get("summary") or {}
    lines = [
        f"{answer['n_nodes']} nodes ({answer['path']}), {answer['cable_model']} cables, "
        f"{answer['tension_method']} tensions, {answer['statics']} statics",
    ]
    statuses = answer.get("status") or []
    not_ok = [s for s in statuses if s != "ok"]
    if not_ok:
        reasons = answer.get("reason") or []
        counted: dict[str, int] = {}
        for index, status in enumerate(statuses):
            if status != "ok":
                why = reasons[index] if index < len(reasons) and reasons[index] else status
                counted[why] = counted.get(why, 0) + 1
        lines.append(
            f"{len(not_ok)} node(s) not solved: "
            + ", ".join(f"{count} {why}" for why, count in sorted(counted.items()))
        )
    for key, text in (
        ("nodes_outside_workspace", "nodes outside the workspace"),
        ("tension_jumps", "tension jumps at nodes"),
    ):
        value = summary.get(key)
        if isinstance(value, list):
            lines.append(f"{text}: {len(value)}")
        elif value is not None:
            lines.append(f"{text}: {value}")
    for key, text in (
        ("min_sag", "smallest sag"),
        ("max_sag", "largest sag"),
        ("max_abs_error", "largest |surrogate - exact| sag"),
        ("rmse", "surrogate RMSE"),
    ):
        if summary.get(key) is not None:
            lines.append(f"{text}: {_mm(summary[key])}")
    for model, stats in (summary.get("position_error") or {}).items():
        turned = stats.get("orientation_max")
        lines.append(
            f"positioning error of {model}: max {_mm(stats.get('max'))}, "
            f"RMSE {_mm(stats.get('rmse'))}"
            + (f"; orientation max {turned:.3g} rad" if isinstance(turned, int | float) else "")
        )
    lines += [f"note: {hint}" for hint in hint_texts(answer)]
    return lines


def hint_texts(answer: dict[str, Any]) -> list[str]:
    """The service's ``hints`` about a whole request (e.g. most poses outside the frame: are
    they in mm?), as text."""
    hints = answer.get("hints")
    if not isinstance(hints, list):
        return []
    texts = []
    for hint in hints:
        if isinstance(hint, dict):
            hint = hint.get("message") or hint.get("detail")
        if hint:
            texts.append(str(hint))
    return texts


def write_nodes_csv(answer: dict[str, Any], target: Path) -> None:
    """One row per node: x, y, z (a platform's roll, pitch, yaw too), status (and reason),
    in_workspace, the per-cable columns and the positioning error of each model (m; a
    platform's orientation error too, rad)."""
    nodes = answer["nodes"]
    pose = POSITION + (ORIENTATION if nodes and len(nodes[0]) == 6 else ())
    n_cables = max((len(row) for row in answer.get("cable_length") or [] if row), default=0)
    fields = [name for name in PER_CABLE if answer.get(name) is not None]
    models = list((answer.get("position_error") or {}).keys())
    reasons = answer.get("reason")
    header = ["node", *pose, "status"]
    header += ["reason"] if reasons is not None else []
    header += ["in_workspace"]
    header += [f"{name}_{cable + 1}" for name in fields for cable in range(n_cables)]
    header += [f"position_error_{model}" for model in models]
    turned = [m for m in models if "orientation_error" in answer["position_error"][m]]
    header += [f"orientation_error_{model}" for model in turned]
    rows: list[list[Any]] = []
    for index, point in enumerate(nodes):
        row: list[Any] = [index, *point, answer["status"][index]]
        if reasons is not None:
            row.append(reasons[index])
        row.append(str(answer["in_workspace"][index]).lower())
        for name in fields:
            values = answer[name][index]
            row += values if values is not None else [None] * n_cables
        for model in models:
            row.append(answer["position_error"][model]["position_error"][index])
        for model in turned:
            row.append(answer["position_error"][model]["orientation_error"][index])
        rows.append(row)
    write_table(target, header, rows, f"{len(nodes)} nodes")


@app.command("evaluate")
def evaluate(
    robot: RobotOption = None,
    closed_curve: Annotated[
        bool,
        typer.Option(
            "--closed-curve",
            help="The seed's closed curve (eq. 7), or one inside the robot's workspace box",
        ),
    ] = False,
    waypoints: Annotated[
        Path | None,
        typer.Option(
            help="CSV of waypoints x,y,z in m, or a platform robot's x,y,z,roll,pitch,yaw "
            "(m, rad; a header naming the columns is used)",
            exists=True,
            dir_okay=False,
        ),
    ] = None,
    center: Annotated[
        str | None, typer.Option(help="Closed curve: its centre cx,cy,cz in m")
    ] = None,
    radii: Annotated[str | None, typer.Option(help="Closed curve: its radii a,b in m")] = None,
    nodes: Annotated[int, typer.Option(min=3, help="Closed curve: nodes along it")] = 360,
    step: Annotated[
        float | None, typer.Option(min=0, help="Waypoints: a node every STEP m along each segment")
    ] = None,
    nodes_per_segment: Annotated[
        int | None, typer.Option(min=1, help="Waypoints: this many pieces per segment [20]")
    ] = None,
    surrogate: Annotated[
        str | None,
        typer.Option(help="A registered model to compare: name@alias, name/version or name"),
    ] = None,
    position_error: Annotated[
        bool,
        typer.Option(
            "--position-error",
            help="Also the positioning error of straight cables, the decoupled statics (and "
            "the surrogate, with --surrogate): how far their lengths put the effector",
        ),
    ] = False,
    cable_model: CableModelOption = None,
    tension_method: TensionMethodOption = None,
    statics: StaticsOption = None,
    plot: Annotated[
        str | None,
        typer.Option(
            help="With a .png --output: sag, lengths, tensions or position_error "
            "[default: position_error with --position-error, else sag]"
        ),
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option(
            "--output",
            "-o",
            help="results.csv (one row per node; `-`: standard output) or plot.png",
        ),
    ] = None,
    url: ServiceOption = None,
    token: TokenOption = None,
) -> None:
    """Evaluate a path on the service's robot, node by node; prints a summary (lengths in mm)
    and writes the nodes as CSV or a plot as PNG."""
    if robot is None:
        raise typer.BadParameter(
            "name the robot on the service: --robot NAME", param_hint="--robot"
        )
    if closed_curve == (waypoints is not None):
        raise typer.BadParameter(
            "give --closed-curve or --waypoints FILE (one of them)", param_hint="--closed-curve"
        )
    if step is not None and nodes_per_segment is not None:
        raise typer.BadParameter(
            "give --step or --nodes-per-segment, not both", param_hint="--step"
        )
    png = output is not None and output.suffix.lower() == ".png"
    if plot is not None and plot not in ("sag", "lengths", "tensions", "position_error"):
        raise typer.BadParameter(
            f"sag, lengths, tensions or position_error, got {plot!r}", param_hint="--plot"
        )
    with service_client(url, token) as service:
        path: dict[str, Any]
        if closed_curve:
            described = service.call("GET", f"/robots/{robot}")
            default_center, default_radii = closed_curve_in(described.get("workspace_box"))
            path = {
                "type": "ellipse",
                "center": numbers(center, 3, "--center") if center else default_center,
                "radii": numbers(radii, 2, "--radii") if radii else default_radii,
                "nodes": nodes,
            }
        else:
            assert waypoints is not None
            points = read_waypoints_csv(waypoints)
            if len(points) < 2:
                raise typer.BadParameter(
                    f"{waypoints} holds {len(points)} point(s); a path needs 2 or more",
                    param_hint="--waypoints",
                )
            path = {"type": "waypoints", "points": points}
            if step is not None:
                path["step"] = step
            else:
                path["nodes_per_segment"] = nodes_per_segment or 20
        body: dict[str, Any] = {"path": path}
        for key, value in (
            ("cable_model", cable_model),
            ("tension_method", tension_method),
            ("statics", statics),
            ("surrogate", surrogate),
        ):
            if value is not None:
                body[key] = value
        if position_error:
            body["position_error"] = ["straight", "decoupled"] + (
                ["surrogate"] if surrogate else []
            )
        route = f"/robots/{robot}/trajectories/evaluate"
        answer = dict(service.call("POST", route, json=body))
        if png:
            assert output is not None
            kind = plot or ("position_error" if position_error else "sag")
            image = service.send("POST", route, json=body, params={"format": "png", "plot": kind})
            output.write_bytes(image.content)
    for line in summary_lines(answer):
        typer.echo(line, err=output is not None and str(output) == "-")
    if png:
        typer.echo(f"wrote the {kind} plot to {output}", err=True)
    elif output is not None:
        write_nodes_csv(answer, output)
