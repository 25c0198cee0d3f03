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
from matplotlib.ticker import FuncFormatter, LogFormatter
from numpy.typing import ArrayLike

from cdpr.options import IKOptions
from cdpr.positioning import PositioningMap
from cdpr.robot import Robot
from cdpr.surrogate import SagModel
from cdpr.trajectory import TrajectoryEvaluation
from cdpr.types import FloatArray
from cdpr.workspace import grid_points, is_feasible, resolve_box

MM = 1000.0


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


def _shade_outside(ax: Any, x: FloatArray, inside: np.ndarray) -> None:
    for k in np.flatnonzero(~inside):
        ax.axvspan(x[k] - 0.5 * _step(x), x[k] + 0.5 * _step(x), color="0.85", lw=0)


def _step(x: FloatArray) -> float:
    return float(np.median(np.diff(x))) if x.size > 1 else 1.0


def trajectory_sag(result: TrajectoryEvaluation) -> Figure:
    """Sag of every cable along the path: exact, and predicted where a surrogate was given."""
    x, label = _axis_x(result)
    figure, axes = _cables_figure(result, f"Cable sag along the {result.path.name} path")
    for i, ax in enumerate(axes):
        _shade_outside(ax, x, result.in_workspace)
        ax.plot(x, result.ik.sag_length[:, i] * MM, label="exact", color="C0")
        if result.sag_predicted is not None:
            ax.plot(x, result.sag_predicted[:, i] * MM, label="surrogate", color="C1", ls="--")
        for k in result.summary["tension_jumps"]:
            ax.axvline(x[k], color="C3", lw=0.6, alpha=0.5)
        ax.set_ylabel(f"cable {i + 1}\nsag (mm)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel(label)
    return figure


def _per_cable_lines(result: TrajectoryEvaluation, values: FloatArray, *, ylabel: str,
                     title: str, dotted: FloatArray | None = None,
                     jumps: bool = False) -> Figure:
    """One line per cable of ``values`` (n, m) along the path, optionally a dotted companion."""
    x, label = _axis_x(result)
    figure = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = figure.subplots()
    for i in range(values.shape[1]):
        ax.plot(x, values[:, i], color=f"C{i}", label=f"cable {i + 1}")
        if dotted is not None:
            ax.plot(x, dotted[:, i], color=f"C{i}", ls=":", lw=0.8)
    if jumps:
        for k in result.summary["tension_jumps"]:
            ax.axvline(x[k], color="C3", lw=0.6, alpha=0.5)
    ax.set_xlabel(label)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    return figure


def trajectory_lengths(result: TrajectoryEvaluation) -> Figure:
    """Cable length (unstrained, with sag) and chord of every cable along the path."""
    return _per_cable_lines(
        result, result.ik.cable_length * MM, dotted=result.ik.chord_length * MM,
        ylabel="length (mm); dotted: chord",
        title=f"Cable lengths along the {result.path.name} path",
    )


def trajectory_tensions(result: TrajectoryEvaluation) -> Figure:
    """Tension at the end effector of every cable along the path; jumps marked in red."""
    return _per_cable_lines(
        result, result.ik.tension_effector, ylabel="tension (N)", jumps=True,
        title=f"Cable tensions along the {result.path.name} path "
              f"({len(result.summary['tension_jumps'])} jumps)",
    )


def workspace(robot: Robot, *, box: ArrayLike | None = None, shape: tuple[int, int, int] = (
        25, 25, 12), cable_model: str | None = None, tension_method: str | None = None,
        statics: str | None = None, options: IKOptions | None = None) -> Figure:
    """The wrench-feasible points of a grid over the box, in 3-D, with the anchors.

    The methods are those of :func:`cdpr.workspace.is_feasible` (defaults ``catenary``,
    ``lp``, ``decoupled``; the seed's Fig. 3 is ``cable_model="straight"``, the same points
    for the ``paper`` robot under decoupled statics).
    """
    low, high = resolve_box(robot, box)
    points = grid_points((low, high), shape)
    feasible = is_feasible(robot, points, cable_model=cable_model,
                           tension_method=tension_method, statics=statics, options=options)
    figure = Figure(figsize=(6.5, 6.0), layout="constrained")
    ax = figure.add_subplot(projection="3d")
    inside = points[feasible]
    ax.scatter(inside[:, 0], inside[:, 1], inside[:, 2], s=2, c=inside[:, 2], cmap="viridis",
               alpha=0.5)
    ax.scatter(*robot.anchors.T, color="C3", s=30, marker="^", label="anchors")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"Wrench-feasible workspace: {feasible.mean():.0%} of the box")
    ax.legend(fontsize="small")
    return figure


def response_surface(model: SagModel, robot: Robot, *, z: float, cable: int = 0,
                     box: ArrayLike | None = None, resolution: int = 60) -> Figure:
    """A surrogate's predicted sag of one cable over the horizontal plane at height z."""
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
    sag = prediction[:, cable].reshape(grid_x.shape) * MM
    figure = Figure(figsize=(6.5, 5.0), layout="constrained")
    ax = figure.add_subplot(projection="3d")
    ax.plot_surface(grid_x, grid_y, sag, cmap="viridis", linewidth=0)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("sag (mm)")
    ax.set_title(f"Predicted sag of cable {cable + 1} at z = {z:g} m")
    return figure


def error_histogram(error: ArrayLike, *, bins: int = 40) -> Figure:
    """Histogram of surrogate minus exact sag, one colour per cable ((n,) or (n, m), m)."""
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
        ax.hist(finite[:, i], bins=edges.tolist(), histtype="step", label=f"cable {i + 1}")
    ax.set_xlabel("surrogate - exact sag (mm)")
    ax.set_ylabel("count")
    ax.set_title("Error histogram")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    return figure


def training_curves(train_rmse: ArrayLike, check_rmse: ArrayLike | None = None) -> Figure:
    """Training (solid) and checking (dashed) RMSE per epoch, (epochs, k) arrays, m."""
    train = np.asarray(train_rmse, dtype=np.float64)
    if train.ndim == 1:
        train = train[:, None]
    check = None if check_rmse is None else np.asarray(check_rmse, dtype=np.float64).reshape(
        train.shape[0], -1)
    epochs = np.arange(1, train.shape[0] + 1)
    figure = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = figure.subplots()
    for i in range(train.shape[1]):
        ax.plot(epochs, train[:, i] * MM, color=f"C{i}", label=f"output {i + 1} training")
        if check is not None:
            ax.plot(epochs, check[:, i] * MM, color=f"C{i}", ls="--",
                    label=f"output {i + 1} checking")
    ax.set_xlabel("epoch")
    ax.set_ylabel("RMSE (mm)")
    ax.set_yscale("log")
    # Plain numbers on the log axis (2, 3, 4 mm), not "3.4×10⁰": RMSEs span a decade or two.
    ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _position: f"{value:g}"))
    ax.yaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.5)))
    ax.set_title("Training curves")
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
    mesh = ax.pcolormesh(xs, ys, np.ma.masked_invalid(values), shading="nearest",
                         cmap="viridis")
    figure.colorbar(mesh, ax=ax, label="positioning error (mm)")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    finite = values[np.isfinite(values)]
    worst = f", max {finite.max():.2f} mm" if finite.size else ""
    ax.set_title(f"{model}: positioning error at z = {heights[layer]:.2f} m{worst}")
    return figure
