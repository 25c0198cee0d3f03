"""cdpr.plots: every figure renders to a valid PNG with the headless canvas."""

from __future__ import annotations

import io

import numpy as np
import pytest
from matplotlib.image import imread

from cdpr import plots, presets
from cdpr.statics import inverse_kinematics
from cdpr.trajectory import ellipse, evaluate, table_ii, timed


class _Exact:
    """A 'surrogate' that is the exact sag plus 1 mm: enough to draw both curves."""

    def __init__(self, robot) -> None:
        self.robot = robot

    def predict(self, X):
        return np.nan_to_num(inverse_kinematics(self.robot, X).sag_length) + 1e-3


def _decode(png: bytes) -> np.ndarray:
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(io.BytesIO(png), format="png")
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    # not a blank canvas
    assert np.std(image[..., :3]) > 0.01
    return image


@pytest.fixture(scope="module")
def closed_curve():
    robot = presets.paper()
    return robot, evaluate(robot, ellipse(nodes=120), surrogate=_Exact(robot))


def test_trajectory_figures_render(closed_curve) -> None:
    _, result = closed_curve
    for figure in (
        plots.trajectory_sag(result),
        plots.trajectory_lengths(result),
        plots.trajectory_tensions(result),
    ):
        _decode(plots.to_png(figure))


def test_timed_path_uses_time_on_the_axis() -> None:
    robot = presets.paper()
    result = evaluate(robot, timed(table_ii(step=0.2), speed=0.5, acceleration=0.5))
    figure = plots.trajectory_sag(result)
    assert figure.axes[-1].get_xlabel() == "time (s)"
    _decode(plots.to_png(figure))


def test_workspace_response_histogram_and_curves_render(closed_curve) -> None:
    robot, result = closed_curve
    _decode(plots.to_png(plots.workspace(robot, shape=(8, 8, 5))))
    _decode(plots.to_png(plots.response_surface(_Exact(robot), robot, z=1.0, resolution=12)))
    _decode(plots.to_png(plots.error_histogram(result.error)))
    epochs = np.linspace(0.01, 0.002, 30)[:, None] * np.ones((1, 4))
    _decode(plots.to_png(plots.training_curves(epochs, 1.1 * epochs)))


def test_response_surface_checks_the_cable() -> None:
    robot = presets.paper()
    with pytest.raises(ValueError, match="cable"):
        plots.response_surface(_Exact(robot), robot, z=1.0, cable=7, resolution=5)


def _legend(figure) -> list[str]:
    return [
        text.get_text()
        for ax in figure.axes
        if ax.get_legend()
        for text in ax.get_legend().get_texts()
    ]


def test_legends_and_labels_say_what_is_drawn(closed_curve) -> None:
    """Issue 13: "output 1" -> "cable 1"; a kept-epoch marker; tension jumps, the nodes
    outside the workspace and the tension limits in the legend; the chords visible; split and
    version in the histogram's title; plain log ticks; a colorbar on the workspace."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    robot, result = closed_curve
    epochs = np.geomspace(0.0015, 0.0008, 30)[:, None] * np.ones((1, 4))
    curves = plots.training_curves(
        epochs, 1.1 * epochs, best_epoch=[29, 29, 10, 3], title="sag version 2"
    )
    labels = _legend(curves)
    assert "cable 1 training" in labels and "cable 4 checking" in labels
    assert "epoch kept" in labels and not any("output" in label for label in labels)
    FigureCanvasAgg(curves).draw()
    ax = curves.axes[0]
    low, high = ax.get_ylim()
    ticks = [
        t.get_text()
        for t, v in zip(ax.get_yticklabels(), ax.get_yticks(), strict=True)
        if low <= v <= high
    ]
    assert len(ticks) >= 2 and not any("e" in tick for tick in ticks), ticks
    assert "sag version 2" in ax.get_title()

    wide = evaluate(robot, ellipse(radii=[3.9, 3.9], nodes=80))
    tensions = plots.trajectory_tensions(wide, robot)
    labels = _legend(tensions)
    assert any(label.startswith("tension jump") for label in labels)
    assert "outside the workspace (not solved)" in labels
    assert any(label.startswith("tension limits 80 and 3000 N") for label in labels)
    lengths = plots.trajectory_lengths(result)
    assert "chord (dotted)" in _legend(lengths) and len(lengths.axes) == 2
    histogram = plots.error_histogram(result.error, title="sag version 2, check split")
    assert "check split" in histogram.axes[0].get_title()
    space = plots.workspace(robot, shape=(6, 6, 4))
    assert any(ax.get_ylabel() == "z (m)" for ax in space.axes[1:])  # the colorbar


def test_the_response_surface_says_where_it_clipped() -> None:
    robot = presets.paper()

    class Negative:
        def predict(self, X):
            return np.full((len(X), 4), -1e-4)

    figure = plots.response_surface(Negative(), robot, z=1.0, resolution=6)
    assert "clipped at 0 on 100% of the plane" in figure.axes[0].get_title()
    _decode(plots.to_png(figure))


def test_response_surface_is_masked_outside_the_data_and_the_histogram_is_log() -> None:
    robot = presets.paper()
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (0.5, 1.5)])
    inside = plots._inside_hull(corners, np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]]))
    assert inside.tolist() == [True, False]
    figure = plots.response_surface(_Exact(robot), robot, z=1.0, resolution=15, data=corners)
    title = figure.axes[0].get_title()
    assert "shown only inside the training data's hull" in title
    # 15 x 15 over [-3.5, 3.5]^2; the hull [-1, 1]^2 holds 5 x 5 of them (11 %).
    assert "(11% of the plane)" in title
    histogram = plots.error_histogram(np.array([0.001, 0.002, 0.0021, 0.05]))
    assert histogram.axes[0].get_yscale() == "log"
