"""The seed paper's experiments rerun with cdpr: figures (PNG) and the numbers behind them.

Trains the paper's surrogate (4 cables, 27 rules, Gaussian MFs, 3998 + 1001 points from
``sample_workspace``) for ``lp`` and ``min_norm`` tensions, evaluates both along the seed's closed
curve (eq. 7, 360 nodes) and its Table II path (5 cm steps), and writes the figures to
``docs/figures/`` and a table of figures to stdout (copied into docs/paper-reproduction.md).

Run: ``make figures`` (or ``.venv/bin/python scripts/paper_figures.py [--out docs/figures]
[--method lm|hybrid]``). It writes docs, it is not a benchmark: ``make bench`` does not run it.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from seed_setting import figure_writer, train_surrogate  # noqa: E402

from cdpr import plots, presets  # noqa: E402
from cdpr.anfis import metrics  # noqa: E402
from cdpr.trajectory import ellipse, evaluate, table_ii  # noqa: E402

MM = 1000.0


def _join(values, spec: str, scale: float = 1.0) -> str:
    return " ".join(format(float(v) * scale, spec) for v in np.atleast_1d(values))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/figures")
    parser.add_argument("--method", default="hybrid", choices=["hybrid", "lm"])
    parser.add_argument("--epochs", type=int, default=100)
    args = parser.parse_args()
    out = Path(args.out)
    save = figure_writer(out)
    robot = presets.paper()

    save("fig3_workspace", plots.workspace(robot))
    print(f"ANFIS: 27 rules, Gaussian MFs, {args.method}, {args.epochs} epochs; errors in mm")
    model_rows: list[str] = []
    path_rows: list[str] = []
    for tension_method in ("lp", "min_norm"):
        model, data, check = train_surrogate(
            robot, tension_method, method=args.method, epochs=args.epochs
        )
        checking_error = None
        for split, sample in (("training", data), ("checking", check)):
            predicted = model.predict(sample.points)
            truth = sample.ik.sag_length
            if split == "checking":
                checking_error = predicted - truth
            model_rows.append(
                f"| {tension_method} | {split} | "
                f"{_join(metrics.pearson_r(truth, predicted), '.4f')} | "
                f"{_join(metrics.rmse(truth, predicted), '.2f', MM)} | "
                f"{_join(metrics.max_abs_error(truth, predicted), '.1f', MM)} |"
            )
        save(
            f"fig6_response_surface_{tension_method}",
            plots.response_surface(model, robot, z=1.0, cable=0),
        )
        save(
            f"fig7_error_histogram_{tension_method}",
            plots.error_histogram(checking_error, title=f"{tension_method} model, checking data"),
        )
        save(
            f"training_curves_{tension_method}",
            plots.training_curves(
                model.history_.train_rmse,
                model.history_.check_rmse,
                best_epoch=model.history_.best_epoch,
                title=f"{tension_method} data",
            ),
        )
        for path_name, path in (
            ("closed_curve", ellipse(nodes=360)),
            ("table_ii", table_ii(step=0.05)),
        ):
            result = evaluate(robot, path, tension_method=tension_method, surrogate=model)
            summary = result.summary
            figure_name = "fig8" if path_name == "closed_curve" else "fig10"
            save(f"{figure_name}_sag_{path_name}_{tension_method}", plots.trajectory_sag(result))
            if tension_method == "lp":
                save(f"fig9_lengths_{path_name}", plots.trajectory_lengths(result))
                save(f"tensions_{path_name}_lp", plots.trajectory_tensions(result, robot))
            worst_node = summary["max_error_node"]
            near_jump = min((abs(worst_node - k) for k in summary["tension_jumps"]), default=None)
            path_rows.append(
                f"| {tension_method} | {path_name} ({summary['nodes']} nodes) | "
                f"{summary['min_sag'] * MM:.2f} to {summary['max_sag'] * MM:.1f} | "
                f"{summary['max_abs_error'] * MM:.1f} (node {worst_node}, cable "
                f"{summary['max_error_cable'] + 1}) | {summary['rmse'] * MM:.2f} | "
                f"{len(summary['tension_jumps'])} | "
                f"{'-' if near_jump is None else near_jump} |"
            )
    # The effect of the statics: the same fits on data from the exact (coupled) statics.
    for tension_method in ("lp", "min_norm"):
        model, data, check = train_surrogate(
            robot, tension_method, method=args.method, epochs=args.epochs, statics="coupled"
        )
        predicted = model.predict(check.points)
        truth = check.ik.sag_length
        model_rows.append(
            f"| {tension_method}, coupled | checking | "
            f"{_join(metrics.pearson_r(truth, predicted), '.4f')} | "
            f"{_join(metrics.rmse(truth, predicted), '.2f', MM)} | "
            f"{_join(metrics.max_abs_error(truth, predicted), '.1f', MM)} |"
        )
        result = evaluate(
            robot,
            ellipse(nodes=360),
            tension_method=tension_method,
            statics="coupled",
            surrogate=model,
        )
        summary = result.summary
        path_rows.append(
            f"| {tension_method}, coupled | closed_curve ({summary['nodes']} nodes) | "
            f"{summary['min_sag'] * MM:.2f} to {summary['max_sag'] * MM:.1f} | "
            f"{summary['max_abs_error'] * MM:.1f} (node {summary['max_error_node']}, cable "
            f"{summary['max_error_cable'] + 1}) | {summary['rmse'] * MM:.2f} | "
            f"{len(summary['tension_jumps'])} | - |"
        )
    print("| tensions | data | r, cables 1-4 | RMSE | max abs error |")
    print("|---|---|---|---|---|")
    print("\n".join(model_rows))
    print()
    print(
        "| tensions | path | sag range | largest error | RMSE | tension jumps | "
        "nodes from the largest error to the nearest jump |"
    )
    print("|---|---|---|---|---|---|---|")
    print("\n".join(path_rows))
    print(f"figures written to {out}/")


if __name__ == "__main__":
    main()
