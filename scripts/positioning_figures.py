"""What the seed paper's method costs at the end effector: positioning errors and their figures.

For the ``paper`` robot: the positioning error (how far the effector settles from where it was
sent, exact sagging cables, :mod:`cdpr.positioning`) of straight cables (chords), of the seed's
decoupled statics and of its 27-rule ANFIS surrogates (chord + predicted sag), with ``lp`` and
``min_norm`` tensions, over a grid of the workspace box and along the seed's two paths (the
closed curve, eq. 7, 360 nodes; Table II in 5 cm steps). The surrogates are trained in-process
as docs/paper-reproduction.md describes (3998 + 1001 points of ``sample_workspace``, seeds 1
and 2, decoupled statics; 3 Gaussian MFs per input, Jang's hybrid rule, 100 epochs).

Prints the table (millimetres) for docs/paper-reproduction.md and writes the figures to
``docs/figures/``. Run: ``.venv/bin/python scripts/positioning_figures.py [--out DIR]``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from seed_setting import figure_writer, train_surrogate  # noqa: E402

from cdpr import plots, presets  # noqa: E402
from cdpr.positioning import workspace_map  # noqa: E402
from cdpr.trajectory import ellipse, evaluate, table_ii  # noqa: E402

MM = 1000.0
MODELS = ("straight", "decoupled", "surrogate")
GRID = (29, 29, 12)  # 25 cm across the box, 25 cm in height


def _cell(entry: dict) -> str:
    return f"{entry['max'] * MM:.2f} / {entry['rmse'] * MM:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/figures")
    parser.add_argument("--epochs", type=int, default=100)
    args = parser.parse_args()
    out = Path(args.out)
    save = figure_writer(out)
    robot = presets.paper()

    rows: dict[str, list[str]] = {}
    counted: list[str] = []
    notes: list[str] = []
    started = time.perf_counter()
    for tension_method in ("lp", "min_norm"):
        model, _, _ = train_surrogate(robot, tension_method, epochs=args.epochs)
        grid = workspace_map(
            robot, MODELS, shape=GRID, tension_method=tension_method, surrogate=model
        )
        cells = {name: [_cell(entry)] for name, entry in grid.summary().items()}
        for name, entry in grid.summary().items():
            error = grid.result.error[name]
            worst = grid.points[entry["max_node"]]
            notes.append(
                f"{name} ({tension_method}): 99th percentile "
                f"{np.nanpercentile(error, 99) * MM:.2f} mm, median "
                f"{np.nanmedian(error) * MM:.2f} mm, max at {worst.round(2).tolist()}"
            )
        cells["nodes"] = [f"{grid.summary()['straight']['nodes']} grid points"]
        for path_name, path in (
            ("closed_curve", ellipse(nodes=360)),
            ("table_ii", table_ii(step=0.05)),
        ):
            result = evaluate(
                robot, path, tension_method=tension_method, surrogate=model, position_error=MODELS
            )
            summary = result.summary["position_error"]
            for name in MODELS:
                cells[name].append(_cell(summary[name]))
            cells["nodes"].append(f"{summary['straight']['nodes']} nodes")
            save(
                f"position_error_{path_name}_{tension_method}",
                plots.position_error_along_path(result),
            )
        for name in MODELS:
            if name != "straight" or tension_method == "lp":
                save(
                    f"position_error_map_{name}_{tension_method}",
                    plots.position_error_map(grid, name, z=1.0),
                )
        if tension_method == "lp":  # the chords do not depend on the tensions
            rows["straight cables (chords)"] = cells["straight"]
        rows[f"decoupled statics, `{tension_method}`"] = cells["decoupled"]
        rows[f"27-rule ANFIS, `{tension_method}`"] = cells["surrogate"]
        counted.append(f"{tension_method}: " + ", ".join(cells["nodes"]))
    print(
        f"positioning error, max / RMSE in mm (exact sagging cables; "
        f"{time.perf_counter() - started:.1f} s in all)"
    )
    print("| cable lengths from | workspace box | closed curve | Table II |")
    print("|---|---|---|---|")
    for name, cells in rows.items():
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("counted: " + "; ".join(counted))
    print("\n".join(notes))
    print(f"figures written to {out}/")


if __name__ == "__main__":
    main()
