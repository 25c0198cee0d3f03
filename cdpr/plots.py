"""Figures of the seed paper, with matplotlib's headless Agg canvas (no display needed).

Each function returns a :class:`matplotlib.figure.Figure`; :func:`to_png` renders one to PNG
bytes (what the HTTP API serves with ``?format=png``). Lengths are drawn in millimetres, as in
the paper's figures; the data stay in SI.

- :func:`trajectory_sag` — sag of each cable along a path, exact and surrogate (Fig. 8, 10)
- :func:`trajectory_lengths` — cable lengths along a path (Fig. 9)
- :func:`trajectory_tensions` — cable tensions along a path, with the jumps marked
- :func:`workspace` — the wrench-feasible workspace (Fig. 3)
- :func:`response_surface` — a surrogate's sag over a horizontal plane (Fig. 6)
- :func:`error_histogram` — surrogate minus exact sag (Fig. 7)
- :func:`training_curves` — training and checking RMSE per epoch of a fitted model
- :func:`position_error_along_path` — where each cable model puts the effector, off the path
- :func:`position_error_map` — a model's positioning error over a horizontal slice of the box
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
from numpy.typing import ArrayLike

from cdpr.positioning import PositioningMap
from cdpr.robot import Robot
from cdpr.surrogate import SagModel, clip_sag
from cdpr.trajectory import TrajectoryEvaluation
from cdpr.types import FloatArray
from cdpr.workspace import grid_points, is_feasible, resolve_box

MM = 1000.0
OUTSIDE = "0.85"  # the grey of nodes outside the workspace
JUMP = "C3"


def to_png(figure: Figure, *, dpi: int = 110) -> bytes:
    """PNG bytes of a figure (rendered by the Agg canvas)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    return buffer.getvalue()


def _axis_x(result: TrajectoryEvaluation) -> tuple[FloatArray, str]:
    if result.path.time is not None:
        return result.path.time, "time (s)"
    return np.arange(result.path.nodes.shape[0], dtype=np.float64), "node"


def _cables_figure(result: TrajectoryEvaluation, title: str) -> tuple[Figure, list[Any]]:
    m = result.ik.sag_length.shape[1]
    figure = Figure(figsize=(8.0, 1.9 * m), layout="constrained")
    axes = list(figure.subplots(m, 1, sharex=True, squeeze=False)[:, 0])
    figure.suptitle(title)
    return figure, axes


def _shade_outside(ax: Any, x: FloatArray, inside: np.ndarray) -> bool:
    """Grey bands over the nodes outside the workspace (not solved: gaps in every curve);
    whether there were any."""
    for k in np.flatnonzero(~inside):
        ax.axvspan(x[k] - 0.5 * _step(x), x[k] + 0.5 * _step(x), color=OUTSIDE, lw=0)
    return bool(np.any(~inside))


def _mark_jumps(ax: Any, x: FloatArray, jumps: list[int]) -> None:
    for k in jumps:
        ax.axvline(x[k], color=JUMP, lw=0.6, alpha=0.5)


def _extra_legend(result: TrajectoryEvaluation, outside: bool, jumps: bool) -> list[Any]:
    """Legend entries of the bands and lines that are not curves."""
    entries: list[Any] = []
    if jumps and result.summary["tension_jumps"]:
        entries.append(
            Line2D(
                [],
                [],
                color=JUMP,
                lw=0.8,
                alpha=0.7,
                label=f"tension jump ({len(result.summary['tension_jumps'])})",
            )
        )
    if outside:
        entries.append(Patch(color=OUTSIDE, label="outside the workspace (not solved)"))
    return entries


def _step(x: FloatArray) -> float:
    return float(np.median(np.diff(x))) if x.size > 1 else 1.0


def trajectory_sag(result: TrajectoryEvaluation) -> Figure:
    """Sag of every cable along the path: exact, and predicted where a surrogate was given."""
    x, label = _axis_x(result)
    figure, axes = _cables_figure(result, f"Cable sag along the {result.path.name} path")
    outside = False
    for i, ax in enumerate(axes):
        outside = _shade_outside(ax, x, result.in_workspace)
        ax.plot(x, result.ik.sag_length[:, i] * MM, label="exact", color="C0")
        if result.sag_predicted is not None:
            ax.plot(x, result.sag_predicted[:, i] * MM, label="surrogate", color="C1", ls="--")
        _mark_jumps(ax, x, result.summary["tension_jumps"])
        ax.set_ylabel(f"cable {i + 1}\nsag (mm)")
        ax.grid(alpha=0.3)
    handles, _ = axes[0].get_legend_handles_labels()
    axes[0].legend(
        handles=handles + _extra_legend(result, outside, jumps=True),
        loc="upper right",
        fontsize="small",
    )
    axes[-1].set_xlabel(label)
    return figure


def _per_cable_lines(ax: Any, result: TrajectoryEvaluation, values: FloatArray) -> None:
    x, _ = _axis_x(result)
    for i in range(values.shape[1]):
        ax.plot(x, values[:, i], color=f"C{i}", label=f"cable {i + 1}", lw=1.6)


def trajectory_lengths(result: TrajectoryEvaluation) -> Figure:
    """Cable length (unstrained, with sag) of every cable along the path, with its chord
    drawn dotted on top; below, their difference (the sag), which the top panel's scale of
    metres cannot show."""
    x, label = _axis_x(result)
    figure = Figure(figsize=(8.0, 5.5), layout="constrained")
    top, bottom = figure.subplots(2, 1, sharex=True, height_ratios=(2.2, 1.0))
    outside = _shade_outside(top, x, result.in_workspace)
    _shade_outside(bottom, x, result.in_workspace)
    _per_cable_lines(top, result, result.ik.cable_length)
    for i in range(result.ik.chord_length.shape[1]):
        top.plot(x, result.ik.chord_length[:, i], color="black", ls=(0, (1, 2)), lw=1.1)
    handles, _ = top.get_legend_handles_labels()
    chord = Line2D([], [], color="black", ls=(0, (1, 2)), lw=1.1, label="chord (dotted)")
    top.legend(
        handles=[*handles, chord, *_extra_legend(result, outside, jumps=False)],
        fontsize="small",
        ncol=2,
    )
    top.set_ylabel("length (m)")
    top.set_title(f"Cable lengths along the {result.path.name} path")
    top.grid(alpha=0.3)
    _per_cable_lines(bottom, result, (result.ik.cable_length - result.ik.chord_length) * MM)
    bottom.set_ylabel("length − chord\n(mm)")
    bottom.set_xlabel(label)
    bottom.grid(alpha=0.3)
    return figure


def trajectory_tensions(result: TrajectoryEvaluation, robot: Robot | None = None) -> Figure:
    """Tension at the end effector of every cable along the path, with the tension limits
    (``robot``'s, else none), the jumps (red) and the nodes outside the workspace (grey: not
    solved, so the curves have gaps there)."""
    x, label = _axis_x(result)
    figure = Figure(figsize=(8.0, 4.2), layout="constrained")
    ax = figure.subplots()
    outside = _shade_outside(ax, x, result.in_workspace)
    _per_cable_lines(ax, result, result.ik.tension_effector)
    _mark_jumps(ax, x, result.summary["tension_jumps"])
    extra = _extra_legend(result, outside, jumps=True)
    if robot is not None:
        for value in robot.tension_limits:
            ax.axhline(float(value), color="black", lw=0.9, ls="--")
        low, high = (float(v) for v in robot.tension_limits)
        finite = result.ik.tension_effector[np.isfinite(result.ik.tension_effector)]
        top = max(float(finite.max()) if finite.size else low, low)
        ceiling = 1.08 * min(high, 1.5 * top) if top < high else 1.05 * high
        ax.set_ylim(0.0, ceiling)
        above = " (above the plot)" if high > ceiling else ""
        extra.append(
            Line2D(
                [],
                [],
                color="black",
                lw=0.9,
                ls="--",
                label=f"tension limits {low:g} and {high:g} N{above}",
            )
        )
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + extra, fontsize="small", ncol=2)
    ax.set_xlabel(label)
    ax.set_ylabel("tension at the effector (N)")
    ax.set_title(f"Cable tensions along the {result.path.name} path")
    ax.grid(alpha=0.3)
    return figure


def workspace(
    robot: Robot,
    *,
    box: ArrayLike | None = None,
    shape: tuple[int, int, int] = (25, 25, 12),
    cable_model: str | None = None,
    tension_method: str | None = None,
    statics: str | None = None,
) -> Figure:
    """The wrench-feasible points of a grid over the box, in 3-D, with the anchors.

    The methods are those of :func:`cdpr.workspace.is_feasible` (defaults ``catenary``,
    ``lp``, ``decoupled``; the seed's Fig. 3 is ``cable_model="straight"``, the same points
    for the ``paper`` robot under decoupled statics).
    """
    low, high = resolve_box(robot, box)
    points = grid_points((low, high), shape)
    feasible = is_feasible(
        robot,
        points,
        cable_model=cable_model,
        tension_method=tension_method,
        statics=statics,
    )
    figure = Figure(figsize=(6.5, 6.0), layout="constrained")
    ax = figure.add_subplot(projection="3d")
    inside = points[feasible]
    dots = ax.scatter(
        inside[:, 0],
        inside[:, 1],
        inside[:, 2],
        s=9,
        c=inside[:, 2],
        cmap="viridis",
        alpha=0.85,
        depthshade=False,
        label="feasible poses",
    )
    ax.scatter(*robot.anchors.T, color="C3", s=40, marker="^", label="anchors")
    figure.colorbar(dots, ax=ax, shrink=0.6, pad=0.08, label="z (m)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(
        f"Wrench-feasible workspace: {feasible.sum()} of {feasible.size} grid poses "
        f"({feasible.mean():.0%} of the box)"
    )
    ax.legend(fontsize="small", loc="upper left")
    return figure


def response_surface(
    model: SagModel,
    robot: Robot,
    *,
    z: float,
    cable: int = 0,
    box: ArrayLike | None = None,
    resolution: int = 60,
    data: ArrayLike | None = None,
) -> Figure:
    """A surrogate's predicted sag of one cable over the horizontal plane at height z.

    ``data`` (k, 3), m: the inputs the model was trained on; the surface is drawn only inside
    their convex hull (where the model interpolates), not where it extrapolates."""
    low, high = resolve_box(robot, box)
    xs = np.linspace(low[0], high[0], resolution)
    ys = np.linspace(low[1], high[1], resolution)
    grid_x, grid_y = np.meshgrid(xs, ys)
    points = np.stack([grid_x.ravel(), grid_y.ravel(), np.full(grid_x.size, z)], axis=1)
    prediction = np.asarray(model.predict(points), dtype=np.float64)
    if prediction.ndim == 1:
        prediction = prediction[:, None]
    if not 0 <= cable < prediction.shape[1]:
        raise ValueError(f"`cable` must be in [0, {prediction.shape[1] - 1}], got {cable}")
    clipped_sag, clipped = clip_sag(prediction, robot)
    inside = _inside_hull(data, points)
    sag = np.where(inside, clipped_sag[:, cable], np.nan).reshape(grid_x.shape) * MM
    figure = Figure(figsize=(6.5, 5.0), layout="constrained")
    ax = figure.add_subplot(projection="3d")
    surface = ax.plot_surface(grid_x, grid_y, sag, cmap="viridis", linewidth=0)
    figure.colorbar(surface, ax=ax, shrink=0.6, pad=0.1, label="sag (mm)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("sag (mm)")
    title = f"Predicted sag of cable {cable + 1} at z = {z:g} m"
    masked = float(np.mean(~inside))
    if masked > 0:
        title += f"\nshown only inside the training data's hull ({1 - masked:.0%} of the plane)"
    share = float(np.mean(clipped[:, cable] & inside))
    if share > 0:  # say it: the surface is flat at zero there by clipping, not by the model
        title += (
            f"\nclipped at 0 on {share:.0%} of the plane (the model predicts a negative "
            "sag there; an inextensible cable's is ≥ 0)"
        )
    ax.set_title(title, fontsize="medium")
    return figure


def _inside_hull(data: ArrayLike | None, points: FloatArray) -> np.ndarray:
    """(n,) bool: which points lie in the convex hull of ``data`` (k, 3); all of them without
    data, or when the data are flat (a plane: their hull in x, y then) or too few."""
    from scipy.spatial import Delaunay, QhullError

    everywhere = np.ones(points.shape[0], dtype=bool)
    if data is None:
        return everywhere
    cloud = np.asarray(data, dtype=np.float64).reshape(-1, 3)
    cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
    for columns in ((0, 1, 2), (0, 1)):
        try:
            hull = Delaunay(cloud[:, columns])
        except (QhullError, ValueError, IndexError):
            continue
        tolerance = 1e-9 * (1.0 + float(np.max(np.abs(cloud))))
        inside: np.ndarray = hull.find_simplex(points[:, columns], tol=tolerance) >= 0
        return inside
    return everywhere


def error_histogram(
    error: ArrayLike, *, bins: int = 40, title: str | None = None, first_cable: int = 1
) -> Figure:
    """Histogram of surrogate minus exact sag, one colour per cable ((n,) or (n, m), m).

    ``title`` says what was compared (e.g. the model version and the dataset split); the
    cables are numbered from ``first_cable`` (a one-cable slice of a larger model)."""
    values = np.asarray(error, dtype=np.float64)
    if values.ndim == 1:
        values = values[:, None]
    finite = values[np.all(np.isfinite(values), axis=1)] * MM
    figure = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = figure.subplots()
    if finite.size and np.ptp(finite) > 1e-9 * (1.0 + np.max(np.abs(finite))):
        edges = np.histogram_bin_edges(finite, bins=bins)
    else:  # all errors equal (or none): one bin around the value
        centre = float(finite.flat[0]) if finite.size else 0.0
        edges = np.array([centre - 0.5, centre + 0.5])
    for i in range(values.shape[1]):
        ax.hist(
            finite[:, i],
            bins=edges.tolist(),
            histtype="step",
            lw=1.4,
            label=f"cable {i + first_cable}",
            color=f"C{i + first_cable - 1}",
        )
    ax.set_xlabel("surrogate − exact sag (mm)")
    # A log scale shows the tails, where a linear one shows only the peak.
    ax.set_yscale("log")
    ax.set_ylim(bottom=0.8)
    ax.set_ylabel("count (log scale)")
    ax.set_title(
        f"Error histogram: {title} ({finite.shape[0]} points)"
        if title
        else f"Error histogram ({finite.shape[0]} points)"
    )
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    return figure


def training_curves(
    train_rmse: ArrayLike,
    check_rmse: ArrayLike | None = None,
    *,
    best_epoch: ArrayLike | None = None,
    title: str | None = None,
    first_cable: int = 1,
    target: str = "sag",
) -> Figure:
    """Training (solid) and checking (dashed) RMSE per epoch, (epochs, k) arrays, m, one colour
    per cable (numbered from ``first_cable``); ``best_epoch`` (k,) 0-based marks the epoch whose
    parameters each cable kept (the least checking error). ``target`` ``"horizontal_force"``:
    the RMSE is of ln H (cdpr.anfis.targets), drawn as it is."""
    scale, unit = (1.0, "RMSE of ln H") if target == "horizontal_force" else (MM, "RMSE (mm)")
    train = np.asarray(train_rmse, dtype=np.float64)
    if train.ndim == 1:
        train = train[:, None]
    check = (
        None
        if check_rmse is None
        else np.asarray(check_rmse, dtype=np.float64).reshape(train.shape[0], -1)
    )
    epochs = np.arange(1, train.shape[0] + 1)
    figure = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = figure.subplots()
    kept = None if best_epoch is None else np.atleast_1d(np.asarray(best_epoch, dtype=np.int64))
    for i in range(train.shape[1]):
        name = f"cable {i + first_cable}"
        color = f"C{i + first_cable - 1}"
        ax.plot(epochs, train[:, i] * scale, color=color, label=f"{name} training")
        curve = train
        if check is not None:
            ax.plot(epochs, check[:, i] * scale, color=color, ls="--", label=f"{name} checking")
            curve = check
        if kept is not None and i < kept.size and 0 <= kept[i] < train.shape[0]:
            ax.plot(
                kept[i] + 1,
                curve[kept[i], i] * scale,
                marker="o",
                ms=7,
                mfc="none",
                mec=color,
                mew=1.6,
                ls="none",
            )
    if kept is not None:
        ax.plot([], [], marker="o", ms=7, mfc="none", mec="black", ls="none", label="epoch kept")
    ax.set_xlabel("epoch")
    ax.set_ylabel(unit)
    _log_axis_in_plain_numbers(ax)
    ax.set_title(f"Training curves: {title}" if title else "Training curves")
    ax.legend(fontsize="x-small", ncol=2)
    ax.grid(alpha=0.3, which="both")
    return figure


def _log_axis_in_plain_numbers(ax: Any) -> None:
    """A log y axis labelled with plain decimals (0.5, 1, 2 mm), never "9e−01": ticks at 1, 2
    and 5 of each decade, or at every digit when the curves span less than a decade (so that
    at least two ticks are labelled)."""
    ax.set_yscale("log")
    low, high = ax.get_ylim()
    wide = high > 10 * low
    subs = (1.0, 2.0, 5.0) if wide else tuple(float(k) for k in range(1, 10))
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=subs, numticks=30))
    ax.yaxis.set_major_formatter(FuncFormatter(_plain))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _plain(value: float, _position: Any = None) -> str:
    """0.002 -> "0.002", 5 -> "5", 20 -> "20": decimals, no exponent."""
    text = f"{value:.6f}".rstrip("0").rstrip(".")
    return text if text not in ("", "-0") else "0"


def training_curves_compared(
    curves: dict[str, tuple[ArrayLike, ArrayLike | None]],
    *,
    title: str = "",
    targets: dict[str, str] | None = None,
) -> Figure:
    """Several versions' training (solid) and checking (dashed) RMSE per epoch, their mean
    over cables, m: ``{label: (train (epochs,), check (epochs,) or None)}``, one colour each;
    a label whose ``targets`` entry is ``"horizontal_force"`` is of ln H, drawn as it is."""
    figure = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = figure.subplots()
    kinds = targets or {}
    for i, (label, (train, check)) in enumerate(curves.items()):
        values = np.asarray(train, dtype=np.float64)
        epochs = np.arange(1, values.size + 1)
        scale = 1.0 if kinds.get(label) == "horizontal_force" else MM
        if kinds.get(label) == "horizontal_force":
            label = f"{label} (ln H)"
        ax.plot(epochs, values * scale, color=f"C{i}", label=f"{label} training")
        if check is not None:
            ax.plot(
                epochs,
                np.asarray(check, dtype=np.float64) * scale,
                color=f"C{i}",
                ls="--",
                label=f"{label} checking",
            )
    ax.set_xlabel("epoch")
    ax.set_ylabel(
        "RMSE, mean over cables (mm; ln H where marked)"
        if "horizontal_force" in kinds.values()
        else "RMSE, mean over cables (mm)"
    )
    _log_axis_in_plain_numbers(ax)
    ax.set_title(f"Training curves compared: {title}" if title else "Training curves compared")
    ax.legend(fontsize="x-small", ncol=2)
    ax.grid(alpha=0.3, which="both")
    return figure


def position_error_along_path(result: TrajectoryEvaluation) -> Figure:
    """Positioning error (mm) of each cable model at every node, one line per model: how far
    the effector settles from the node when the winches pay out that model's lengths."""
    if result.positioning is None:
        raise ValueError("`result` has no positioning error: evaluate with `position_error`")
    x, label = _axis_x(result)
    figure = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = figure.subplots()
    _shade_outside(ax, x, result.in_workspace)
    summary = result.positioning.summary(result.in_workspace)
    for i, model in enumerate(result.positioning.models):
        worst = summary[model]["max"]
        legend = model if worst is None else f"{model} (max {worst * MM:.2f} mm)"
        ax.plot(x, result.positioning.error[model] * MM, color=f"C{i}", label=legend)
    ax.set_xlabel(label)
    ax.set_ylabel("positioning error (mm)")
    ax.set_title(f"Positioning error along the {result.path.name} path")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    return figure


def position_error_map(result: PositioningMap, model: str, *, z: float | None = None) -> Figure:
    """A model's positioning error (mm) over the grid's horizontal layer nearest ``z`` (m; the
    middle layer by default), with the anchors seen from above; blank outside the workspace."""
    grid = result.grid(model)
    low, high = result.box
    nx, ny, nz = result.shape
    heights = np.linspace(low[2], high[2], nz) if nz > 1 else np.array([0.5 * (low[2] + high[2])])
    layer = nz // 2 if z is None else int(np.argmin(np.abs(heights - float(z))))
    xs = result.points.reshape(nx, ny, nz, 3)[:, 0, 0, 0]
    ys = result.points.reshape(nx, ny, nz, 3)[0, :, 0, 1]
    values = grid[:, :, layer].T * MM  # rows along y
    figure = Figure(figsize=(6.5, 5.2), layout="constrained")
    ax = figure.subplots()
    mesh = ax.pcolormesh(xs, ys, np.ma.masked_invalid(values), shading="nearest", cmap="viridis")
    figure.colorbar(mesh, ax=ax, label="positioning error (mm)")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    finite = values[np.isfinite(values)]
    worst = f", max {finite.max():.2f} mm" if finite.size else ""
    ax.set_title(f"{model}: positioning error at z = {heights[layer]:.2f} m{worst}")
    return figure
