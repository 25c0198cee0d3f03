"""``cdpr-sag ik``: inverse kinematics in this process (no server), poses from the command
line or a CSV file, a table, JSON or CSV out, optionally with a sag surrogate.

A surrogate is a file here (a version exported as JSON, ``…/export?format=json``, or its
``.fis`` files, one per cable, or their zip). A registered model (``name@alias``) is on a
service: with ``--url`` the solve is sent to that service's ``ik`` route instead, which uses the
version's physics where the options leave the methods out.
"""

from __future__ import annotations

import csv
import io
import json
import math
import sys
import zipfile
from pathlib import Path
from typing import Annotated, Any

import typer

from cdpr.options import DEFAULTS
from cdpr_cli.client import TokenOption, service_client
from cdpr_cli.options import CableModelOption, StaticsOption, TensionMethodOption

PosesArgument = Annotated[
    list[str] | None,
    typer.Argument(
        help="Poses as x,y,z in m, e.g. 0,0,1 -2.8,0,1 (negative numbers need no `--`); a "
        "platform robot's also x,y,z,roll,pitch,yaw (m, rad)",
        show_default=False,
        metavar="X,Y,Z[,ROLL,PITCH,YAW]...",
    ),
]
# Not read from CDPR_URL (as the client commands are): `ik` without --url always solves here.
UrlOption = Annotated[
    str | None,
    typer.Option(
        "--url", help="Solve on the service at this address instead (e.g. http://127.0.0.1:8000)"
    ),
]
PER_CABLE = (
    "chord_length",
    "cable_length",
    "sag_length",
    "tension_anchor",
    "tension_effector",
    "sag_predicted",
    "cable_length_predicted",
)
METHOD_DEFAULTS = dict(DEFAULTS)  # the core's one set of method defaults
ROBOT_HELP = (
    "The robot: with --url its name on the service (name, name@revision or id); here a "
    "preset (paper, paper-elastic, cogiro) or a robot JSON file (API body format) "
    "[default: paper]"
)
PRESET_HELP = "Deprecated: use --robot NAME"
ANGLES = ["roll", "pitch", "yaw"]  # a platform pose's orientation, rad


def choose_robot(robot: str | None, preset: str | None) -> tuple[str, Path | None]:
    """(name, file) from ``--robot`` (a name, or a JSON file when one is there or it ends in
    .json) and the deprecated ``--preset`` (a name)."""
    if preset is not None:
        if robot is not None:
            raise typer.BadParameter("give --robot, not --robot and --preset", param_hint="--robot")
        typer.echo("note: --preset is deprecated: use --robot NAME", err=True)
        return preset, None
    if robot is None:
        return "paper", None
    candidate = Path(robot)
    if candidate.is_file():
        return robot, candidate
    if candidate.suffix.lower() == ".json" or candidate.is_dir():
        raise typer.BadParameter(f"no robot file {robot!r}", param_hint="--robot")
    return robot, None


def local_robot(name: str, robot_file: Path | None) -> Any:
    """The robot of a solve in this process: the file's, else the preset ``name``; a
    ValueError naming the choices (a robot of a service needs ``--url``)."""
    from cdpr import presets
    from cdpr.robot import Robot

    if robot_file is not None:
        return Robot.from_dict(json.loads(robot_file.read_text()))
    if name not in presets.PRESETS:
        raise ValueError(
            f"robot {name!r} is not a preset here ({', '.join(sorted(presets.PRESETS))}) nor a "
            "robot JSON file; a robot registered on a service needs --url (the service's address)"
        )
    return presets.get(name)


def parse_pose(text: str, where: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (3, 6) or not all(math.isfinite(v) for v in values):
        if text.startswith("--"):
            raise typer.BadParameter(f"no such option: {text}", param_hint="POSES")
        raise typer.BadParameter(
            f"{where}: a pose is x,y,z (three finite numbers, m) or, of a platform robot, "
            f"x,y,z,roll,pitch,yaw (six: m and rad), got {text!r}",
            param_hint="POSES",
        )
    return values


def read_poses_csv(path: Path) -> list[list[float]]:
    """Rows ``x,y,z`` or ``x,y,z,roll,pitch,yaw`` (a header naming x, y and z, and roll, pitch
    and yaw if it has them, is used if present; other columns are ignored then)."""
    rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8-sig"))))
    rows = [row for row in rows if any(cell.strip() for cell in row)]
    if not rows:
        raise typer.BadParameter(f"{path} holds no pose", param_hint="--input")
    header = [cell.strip().lower() for cell in rows[0]]
    columns = list(range(6 if len(rows[0]) == 6 else 3))
    start = 0
    if {"x", "y", "z"} <= set(header):
        names = ["x", "y", "z"] + (ANGLES if set(ANGLES) <= set(header) else [])
        columns = [header.index(name) for name in names]
        start = 1
    poses = []
    for number, row in enumerate(rows[start:], start=start + 1):
        cells = [row[i].strip() if i < len(row) else "" for i in columns]
        poses.append(parse_pose(",".join(cells), f"{path}, line {number}"))
    return poses


def load_surrogate(path: Path) -> Any:
    """An ANFIS from an exported JSON document, a .fis file, or a zip of .fis files."""
    from cdpr.anfis import ANFIS
    from cdpr.anfis.fis import from_fis_texts

    try:
        if path.suffix.lower() == ".json":
            return ANFIS.from_dict(json.loads(path.read_text(encoding="utf-8")))
        if path.suffix.lower() == ".zip":
            with zipfile.ZipFile(path) as archive:
                names = sorted(
                    (n for n in archive.namelist() if n.lower().endswith(".fis")), key=_natural
                )
                return from_fis_texts([archive.read(n).decode("utf-8") for n in names])
        return from_fis_texts([path.read_text(encoding="utf-8")])
    except (ValueError, KeyError, OSError, zipfile.BadZipFile) as error:
        raise typer.BadParameter(
            f"{path} is not a model this command can read: {error}", param_hint="--surrogate"
        ) from None


def load_surrogate_file(path: Path) -> tuple[Any, dict[str, Any] | None]:
    """The model of a file and the physics it carries (an exported JSON version's `physics`:
    cable_model, tension_method, statics; None: the file does not say)."""
    model = load_surrogate(path)
    if path.suffix.lower() != ".json":
        return model, None
    try:
        physics = json.loads(path.read_text(encoding="utf-8")).get("physics")
    except (ValueError, OSError, AttributeError):
        return model, None
    if not isinstance(physics, dict):
        return model, None
    known = {
        key: physics[key]
        for key in METHOD_DEFAULTS
        if isinstance(physics.get(key), str) and physics[key]
    }
    return model, known or None


def _natural(name: str) -> list[Any]:
    import re

    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def solve_here(
    poses: list[list[float]],
    *,
    preset: str,
    robot_file: Path | None,
    methods: dict[str, str | None],
    surrogate: Path | None,
) -> dict[str, Any]:
    """The ``ik`` route's JSON columns, computed in this process."""
    import numpy as np

    from cdpr.reasons import ik_reasons, unit_hints
    from cdpr.statics import IK_COLUMNS, inverse_kinematics
    from cdpr.surrogate import predict_sag
    from service.kinematics.ik.service import PLATFORM_COLUMNS, within_limits
    from service.kinematics.poses import pose_rows
    from service.kit.responses import dumps

    model, physics = (None, None) if surrogate is None else load_surrogate_file(surrogate)
    # Left out: the surrogate file's physics (an exported version carries it), else the defaults.
    known = physics or {}
    chosen = {
        key: value or known.get(key) or METHOD_DEFAULTS[key] for key, value in methods.items()
    }
    mismatch = [
        f"--{key.replace('_', '-')} {value} (the model's data: {known[key]})"
        for key, value in methods.items()
        if value and known.get(key) and value != known[key]
    ]
    if mismatch:
        typer.echo(
            f"note: {surrogate.name if surrogate else ''} was trained on other physics than "
            f"asked: {'; '.join(mismatch)}; its sag is compared with the asked physics",
            err=True,
        )
    try:
        robot = local_robot(preset, robot_file)
        with np.errstate(all="ignore"):
            result = inverse_kinematics(
                robot,
                pose_rows(poses),
                cable_model=chosen["cable_model"],
                tension_method=chosen["tension_method"],
                statics=chosen["statics"],
            )
    except (ValueError, KeyError) as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    # As the service answers: a cable below the floor makes its pose infeasible, every pose
    # not ok says why, the batch gets its hints (poses in mm?).
    result, reason = ik_reasons(robot, result)
    out: dict[str, Any] = {"robot_id": robot.name, "n_poses": len(poses), **chosen}
    # As the service: a platform robot's answer has its 6-number poses and residual moments.
    names = [n for n in ("poses", *IK_COLUMNS) if robot.platform or n not in PLATFORM_COLUMNS]
    out.update(result.to_columns(("status", *names), as_lists=False))
    out["reason"] = reason.tolist()
    out["hints"] = unit_hints(robot, result.poses, reason)
    flags = within_limits(result, robot)
    out["tensions_within_limits"] = [None if np.isnan(v) else bool(v) for v in flags]
    if surrogate is not None and model is not None:
        if getattr(model, "n_outputs_", robot.n_cables) != robot.n_cables:
            raise typer.BadParameter(
                f"{surrogate} predicts {model.n_outputs_} cables; robot "
                f"{robot.name!r} has {robot.n_cables}",
                param_hint="--surrogate",
            )
        predicted = predict_sag(model, result, robot=robot)
        out["sag_predicted"] = np.ascontiguousarray(predicted.sag)
        out["cable_length_predicted"] = np.ascontiguousarray(predicted.cable_length)
        if physics is None:
            typer.echo(
                f"note: {surrogate.name} does not say which physics it was trained on; "
                f"the exact solve uses {', '.join(chosen.values())}",
                err=True,
            )
    out["tension_limits"] = [float(v) for v in robot.tension_limits]
    return dict(json.loads(dumps(out)))


def solve_on_service(
    poses: list[list[float]],
    *,
    robot: str,
    methods: dict[str, str | None],
    surrogate: str | None,
    url: str,
    token: str | None,
) -> dict[str, Any]:
    body: dict[str, Any] = {
        "poses": poses,
        **{key: value for key, value in methods.items() if value},
    }
    if surrogate is not None:
        body["surrogate"] = surrogate
    with service_client(url, token) as service:
        answer = dict(service.call("POST", f"/robots/{robot}/ik", json=body))
        described = service.call("GET", f"/robots/{robot}")
    answer["tension_limits"] = described["tension_limits"]
    answer["robot_name"] = f"{described['name']} (revision {described['revision']})"
    return answer


def print_table(answer: dict[str, Any], poses: list[list[float]]) -> None:
    low, high = answer["tension_limits"]
    slack = 1e-9 * (high - low)  # as tensions_within_limits: rounding is not a violation
    predicted = answer.get("sag_predicted")
    typer.echo(
        f"robot {answer.get('robot_name', answer['robot_id'])}: {answer['cable_model']}, "
        f"{answer['tension_method']}, {answer['statics']}"
    )
    flagged = False
    reasons = answer.get("reason") or [None] * len(poses)
    moments = answer.get("residual_moment")
    for index, point in enumerate(answer.get("poses") or poses):
        residual = answer["residual_force"][index]
        moment = None if moments is None else moments[index]
        typer.echo(
            f"pose {index} {pose_text(point)}: "
            f"{answer['status'][index]}"
            + (f" ({reasons[index]})" if reasons[index] else "")
            + ("" if residual is None else f", residual {residual:.3g} N")
            + ("" if moment is None else f", {moment:.3g} N m")
        )
        if answer["status"][index] != "ok":
            continue
        typer.echo(
            "  cable  chord [m]  length [m]  sag [mm]"
            + ("  predicted sag [mm]" if predicted is not None else "")
            + "  tension anchor [N]  effector [N]"
        )
        for cable in range(len(answer["cable_length"][index])):
            effector = answer["tension_effector"][index][cable]
            mark = " *" if effector < low - slack else ""
            flagged = flagged or bool(mark)
            typer.echo(
                f"  {cable + 1:5d}  {answer['chord_length'][index][cable]:9.4f}  "
                f"{answer['cable_length'][index][cable]:10.4f}  "
                f"{1e3 * answer['sag_length'][index][cable]:8.3f}"
                + (f"  {1e3 * predicted[index][cable]:18.3f}" if predicted is not None else "")
                + f"  {answer['tension_anchor'][index][cable]:18.1f}  {effector:12.1f}{mark}"
            )
    for hint in answer.get("hints") or []:
        typer.echo(f"note: {hint}", err=True)
    if flagged:
        typer.echo(
            f"* effector tension under the lower limit ({low:g} N): decoupled statics "
            "bound the straight model's tensions, and the catenary's tension at the "
            "effector is smaller by about the cable's weight (docs/physics.md; "
            "--statics coupled bounds it)"
        )


def pose_text(pose: list[float]) -> str:
    """``(x, y, z) m``, and ``(roll, pitch, yaw) rad`` for a 6-number pose."""
    text = f"({pose[0]:g}, {pose[1]:g}, {pose[2]:g}) m"
    if len(pose) == 6:
        text += f" ({pose[3]:g}, {pose[4]:g}, {pose[5]:g}) rad"
    return text


def write_csv(answer: dict[str, Any], poses: list[list[float]], target: Path) -> None:
    n_cables = len(answer["status"]) and max(
        (len(row) for row in answer["cable_length"] if row is not None), default=0
    )
    fields = [name for name in PER_CABLE if answer.get(name) is not None]
    rows: list[list[Any]] = []
    platform = answer.get("poses") is not None and answer.get("residual_moment") is not None
    for index, point in enumerate(answer["poses"] if platform else poses):
        flag = answer["tensions_within_limits"][index]
        row: list[Any] = [
            *point,
            answer["status"][index],
            answer["residual_force"][index],
            *([answer["residual_moment"][index]] if platform else []),
            "" if flag is None else str(flag).lower(),
        ]
        for name in fields:
            row += answer[name][index]
        rows.append(row)
    angles = ANGLES if platform else []
    moment = ["residual_moment"] if platform else []
    header = [
        *["x", "y", "z", *angles, "status", "residual_force", *moment],
        "tensions_within_limits",
    ] + [f"{name}_{cable + 1}" for name in fields for cable in range(n_cables)]
    write_table(target, header, rows, f"{len(poses)} poses")


def write_table(target: Path, header: list[str], rows: list[list[Any]], what: str) -> None:
    """A CSV of ``rows`` under ``header`` (None as an empty cell, floats to the last digit) in
    ``target``, or on standard output for ``-`` (the ``--output`` of ``ik`` and ``fk``)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow(
            [
                "" if cell is None else repr(cell) if isinstance(cell, float) else cell
                for cell in row
            ]
        )
    if str(target) == "-":
        sys.stdout.write(buffer.getvalue())
    else:
        target.write_text(buffer.getvalue(), encoding="utf-8")
        typer.echo(f"wrote {what} to {target}", err=True)


def ik(
    poses: PosesArgument = None,
    input: Annotated[
        Path | None,
        typer.Option(
            "--input",
            "-i",
            help="CSV of poses (x,y,z or x,y,z,roll,pitch,yaw per row; a header naming x, y, "
            "z (roll, pitch, yaw) is used)",
            exists=True,
            dir_okay=False,
        ),
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option("--output", "-o", help="Write a CSV (one row per pose; `-`: standard output)"),
    ] = None,
    robot: Annotated[str | None, typer.Option(help=ROBOT_HELP, show_default=False)] = None,
    preset: Annotated[str | None, typer.Option(help=PRESET_HELP, hidden=True)] = None,
    cable_model: CableModelOption = None,
    tension_method: TensionMethodOption = None,
    statics: StaticsOption = None,
    surrogate: Annotated[
        str | None,
        typer.Option(
            help="A model file (exported JSON, .fis or a zip of .fis) or, with --url, a "
            "registered model: name@alias, name/version or name"
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the API's JSON columns")] = False,
    url: UrlOption = None,
    token: TokenOption = None,
) -> None:
    """Solve inverse kinematics and print cable lengths, sag and tensions; here (no server),
    or with --url on a running service."""
    points = [parse_pose(text, f"pose {index}") for index, text in enumerate(poses or [])]
    if input is not None:
        points += read_poses_csv(input)
    if not points:
        raise typer.BadParameter("give poses (x,y,z ...) or --input poses.csv", param_hint="POSES")
    methods = {"cable_model": cable_model, "tension_method": tension_method, "statics": statics}
    name, robot_file = choose_robot(robot, preset)
    if url is not None:
        if robot_file is not None:
            raise typer.BadParameter(
                "with --url the robot is one of the service's: --robot NAME (register a file "
                "with `cdpr-sag robots create --file`)",
                param_hint="--robot",
            )
        answer = solve_on_service(
            points, robot=name, methods=methods, surrogate=surrogate, url=url, token=token
        )
    else:
        model_file = None
        if surrogate is not None:
            model_file = Path(surrogate)
            if not model_file.is_file():
                raise typer.BadParameter(
                    f"{surrogate!r} is not a file; a registered model "
                    "needs --url (the service that holds it)",
                    param_hint="--surrogate",
                )
        answer = solve_here(
            points, preset=name, robot_file=robot_file, methods=methods, surrogate=model_file
        )
    if output is not None:
        write_csv(answer, points, output)
    if as_json:
        answer.pop("tension_limits", None)
        answer.pop("robot_name", None)
        typer.echo(json.dumps(answer, separators=(",", ":")))
    elif output is None or str(output) != "-":
        print_table(answer, points)
