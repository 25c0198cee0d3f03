"""``cdpr-sag fk``: forward kinematics in this process, where the end effector settles for
given cable lengths (``cdpr.forward.forward_kinematics``), from the command line or a CSV."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Annotated, Any

import typer

from cdpr_cli.client import TokenOption, service_client
from cdpr_cli.solve import (
    ANGLES,
    PRESET_HELP,
    ROBOT_HELP,
    UrlOption,
    choose_robot,
    local_robot,
    write_table,
)

LengthsArgument = Annotated[
    list[str] | None,
    typer.Argument(
        help="Unstrained cable lengths in m, one set per argument: L1,L2,L3,L4 …",
        show_default=False,
        metavar="L1,L2,...",
    ),
]
PER_CABLE = ("cable_length", "chord_length", "sag_length", "tension_anchor", "tension_effector")


def parse_lengths(text: str, where: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if not values or not all(math.isfinite(v) for v in values):
        raise typer.BadParameter(
            f"{where}: a set of lengths is L1,L2,… (finite numbers, m), got {text!r}",
            param_hint="LENGTHS",
        )
    return values


def read_lengths_csv(path: Path) -> list[list[float]]:
    """Rows of lengths (a header of names is skipped when its first cell is not a number)."""
    rows = [
        row
        for row in csv.reader(io.StringIO(path.read_text(encoding="utf-8-sig")))
        if any(cell.strip() for cell in row)
    ]
    if rows:
        try:
            float(rows[0][0])
        except ValueError:
            rows = rows[1:]
    if not rows:
        raise typer.BadParameter(f"{path} holds no set of lengths", param_hint="--input")
    return [
        parse_lengths(",".join(cell.strip() for cell in row), f"{path}, row {number}")
        for number, row in enumerate(rows, start=1)
    ]


def fk(
    lengths: LengthsArgument = None,
    input: Annotated[
        Path | None,
        typer.Option(
            "--input",
            "-i",
            help="CSV of cable lengths (one set per row)",
            exists=True,
            dir_okay=False,
        ),
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option("--output", "-o", help="Write a CSV (one row per set; `-`: standard output)"),
    ] = None,
    robot: Annotated[str | None, typer.Option(help=ROBOT_HELP, show_default=False)] = None,
    preset: Annotated[str | None, typer.Option(help=PRESET_HELP, hidden=True)] = None,
    cable_model: Annotated[str, typer.Option(help="catenary or straight")] = "catenary",
    as_json: Annotated[bool, typer.Option("--json", help="Print the JSON columns")] = False,
    url: UrlOption = None,
    token: TokenOption = None,
) -> None:
    """Forward kinematics here (no server), or with --url on a running service: where the end
    effector settles for given cable lengths, with the cables' sag and tensions."""
    sets = [parse_lengths(text, f"set {index}") for index, text in enumerate(lengths or [])]
    if input is not None:
        sets += read_lengths_csv(input)
    if not sets:
        raise typer.BadParameter(
            "give cable lengths (L1,L2,… per set) or --input lengths.csv", param_hint="LENGTHS"
        )
    name, robot_file = choose_robot(robot, preset)
    if url is not None:
        if robot_file is not None:
            raise typer.BadParameter(
                "with --url the robot is one of the service's: --robot NAME", param_hint="--robot"
            )
        with service_client(url, token) as service:
            described = service.call("GET", f"/robots/{name}")
            columns = dict(
                service.call(
                    "POST",
                    f"/robots/{name}/fk",
                    json={
                        "cable_lengths": sets,
                        "cable_model": cable_model,
                        "fields": ["poses", "residual_force", "within_limits", *PER_CABLE],
                    },
                )
            )
        label = f"{described['name']} (revision {described['revision']})"
        n_cables, limits = len(described["anchors"]), described["tension_limits"]
        columns.pop("robot_id", None)
    else:
        columns, label, n_cables, limits = _solve_here(sets, name, robot_file, cable_model)
    # A platform robot's poses have 6 numbers: x, y, z, roll, pitch, yaw (m, rad).
    angles = ANGLES if columns["poses"] and len(columns["poses"][0]) == 6 else []
    if output is not None:
        header = ["x", "y", "z", *angles, "status", "residual_force", "within_limits"] + [
            f"{name}_{c + 1}" for name in PER_CABLE for c in range(n_cables)
        ]
        rows: list[list[Any]] = []
        for index in range(len(sets)):
            row: list[Any] = [
                *(columns["poses"][index] or [None] * (3 + len(angles))),
                columns["status"][index],
                columns["residual_force"][index],
                str(columns["within_limits"][index]).lower(),
            ]
            for column in PER_CABLE:
                row += columns[column][index] or [None] * n_cables
            rows.append(row)
        write_table(output, header, rows, f"{len(sets)} sets")
    if as_json:
        typer.echo(json.dumps(columns, separators=(",", ":")))
        return
    if output is not None and str(output) == "-":
        return
    typer.echo(f"robot {label}: {cable_model} cables")
    flagged = False
    for index in range(len(sets)):
        pose, status = columns["poses"][index], columns["status"][index]
        if status != "ok":
            reason = (columns.get("reason") or [None] * len(sets))[index]
            typer.echo(f"set {index}: {status}" + (f" ({reason})" if reason else ""))
            continue
        within = "within" if columns["within_limits"][index] else "OUTSIDE"
        orientation = (
            f", (roll, pitch, yaw) = ({pose[3]:.5f}, {pose[4]:.5f}, {pose[5]:.5f}) rad"
            if angles
            else ""
        )
        typer.echo(
            f"set {index}: ok, P = ({pose[0]:.4f}, {pose[1]:.4f}, {pose[2]:.4f}) m{orientation}, "
            f"residual {columns['residual_force'][index]:.3g} N, tensions {within} "
            "the limits"
        )
        if not columns["within_limits"][index]:
            flagged = True
        typer.echo("  cable  length [m]  chord [m]  sag [mm]  tension anchor [N]  effector [N]")
        for cable in range(n_cables):
            typer.echo(
                f"  {cable + 1:5d}  {columns['cable_length'][index][cable]:10.4f}  "
                f"{columns['chord_length'][index][cable]:9.4f}  "
                f"{1e3 * columns['sag_length'][index][cable]:8.3f}  "
                f"{columns['tension_anchor'][index][cable]:18.1f}  "
                f"{columns['tension_effector'][index][cable]:12.1f}"
            )
    for hint in columns.get("hints") or []:
        typer.echo(f"note: {hint}", err=True)
    if flagged:
        typer.echo(
            f"tensions OUTSIDE the limits ({limits[0]:g} to "
            f"{limits[1]:g} N) are reported, not enforced: the effector "
            "settles where its lengths put it"
        )


def _solve_here(
    sets: list[list[float]], name: str, robot_file: Path | None, cable_model: str
) -> tuple[dict[str, Any], str, int, list[float]]:
    """The columns, the robot's name, cable count and tension limits, solved here."""
    import numpy as np

    from cdpr.forward import forward_kinematics

    try:
        model = local_robot(name, robot_file)
        if any(len(row) != model.n_cables for row in sets):
            raise ValueError(
                f"robot {model.name!r} has {model.n_cables} cables: give "
                f"{model.n_cables} lengths per set"
            )
        with np.errstate(all="ignore"):
            result = forward_kinematics(
                model, np.array(sets, dtype=np.float64), cable_model=cable_model
            )
    except (ValueError, KeyError) as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    from cdpr.reasons import fk_reasons

    columns: dict[str, Any] = result.to_columns(
        ("status", "poses", "residual_force", "within_limits", *PER_CABLE)
    )
    # The reason of every set not solved and the batch's hints (lengths in mm?), as the
    # service's `fk` answers them.
    reason, hints = fk_reasons(model, result)
    columns["reason"], columns["hints"] = reason.tolist(), hints
    return columns, model.name, model.n_cables, [float(v) for v in model.tension_limits]
