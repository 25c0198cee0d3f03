"""The seed paper's surrogate setting, shared by the scripts that write docs (not benchmarks).

3998 training and 1001 checking points of ``sample_workspace`` (uniform, seeds 1 and 2, catenary
cables), one first-order Sugeno ANFIS for the sag of every cable: 3 Gaussian membership functions
per input (27 rules), ``seed=0`` (docs/paper-reproduction.md, section IV).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from cdpr import plots
from cdpr.anfis import ANFIS
from cdpr.robot import Robot
from cdpr.workspace import WorkspaceSample, sample_workspace


def train_surrogate(
    robot: Robot,
    tension_method: str,
    *,
    method: str = "hybrid",
    epochs: int = 100,
    statics: str = "decoupled",
) -> tuple[ANFIS, WorkspaceSample, WorkspaceSample]:
    """The seed's surrogate for these tensions, with its training and checking samples."""
    options = dict(
        sampling="uniform", cable_model="catenary", tension_method=tension_method, statics=statics
    )
    data = sample_workspace(robot, 3998, seed=1, **options)
    check = sample_workspace(robot, 1001, seed=2, **options)
    model = ANFIS(mfs_per_input=3, mf_type="gauss", method=method, epochs=epochs, seed=0)
    model.fit(data.points, data.ik.sag_length, X_check=check.points, y_check=check.ik.sag_length)
    return model, data, check


def figure_writer(out: Path) -> Callable[[str, Any], None]:
    """``save(name, figure)``: the figure as ``out/name.png`` at 90 dpi (``out`` made if new)."""
    out.mkdir(parents=True, exist_ok=True)

    def save(name: str, figure: Any) -> None:
        (out / f"{name}.png").write_bytes(plots.to_png(figure, dpi=90))

    return save
