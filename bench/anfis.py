"""ANFIS training benchmark: the seed paper's setting, cdpr.anfis against anfis-toolbox.

The `paper` robot; 3998 training and 1001 checking points from ``sample_workspace`` (uniform,
catenary, decoupled statics); targets the sag of each of the four cables; 27 rules (3 Gaussian
membership functions per input), Jang's hybrid rule, 100 epochs. Both libraries train on the
same data in this process; cdpr.anfis trains the four cables together, anfis-toolbox one
regressor per cable. Repeated for ``lp`` and ``min_norm`` tension distributions, then the
prediction speed of the 4-output model is measured against the exact IK it replaces.

Then (issue 12): ``ANFIS.predict`` in microseconds per pose at 1, 100 and 100,000 poses next to
the exact decoupled IK (``inverse_kinematics`` with its defaults) on the same poses, and the
ratio; the fit's time and peak memory at 4,000, 100,000 and (``--big``) 1,000,000 rows, each in
a fresh process (traced peak and the rise of the peak RSS); the paper's fit idle and beside a
CPU-bound process on the other core, with the library's BLAS pin and without it.

BLAS threads are left as the environment has them: ``cdpr.anfis`` pins its own kernels to one
thread (``cdpr.anfis.threads``), which is what the load test measures. anfis-toolbox runs
under ``threadpool_limits(1)`` so that its timing is not the victim of the same effect.
Run: ``python bench/anfis.py [--repeats N] [--skip-baseline] [--speed-only] [--big]``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Iterator
from unittest import mock

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from cdpr import presets
from cdpr.anfis import ANFIS, engine, metrics, training
from cdpr.anfis.datasets import mackey_glass, sinc_surface, three_input
from cdpr.statics import inverse_kinematics
from cdpr.workspace import sample_workspace

N_TRAIN, N_CHECK, EPOCHS = 3998, 1001, 100
TRAIN_SEED, CHECK_SEED = 1, 2


def machine() -> str:
    """CPU model and core count, from lscpu where available."""
    model = platform.processor() or "unknown CPU"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    blas = ", ".join(
        f"{info['internal_api']} {info['num_threads']} threads"
        for info in threadpool_info()
        if info["user_api"] == "blas"
    )
    return (
        f"{model}, {os.cpu_count()} cores, BLAS default {blas or 'none found'}; "
        f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )


def dataset(tension_method: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(X_train (3998, 3), Y_train (3998, 4), X_check, Y_check), sag in metres."""
    robot = presets.paper()
    common = dict(
        sampling="uniform",
        cable_model="catenary",
        tension_method=tension_method,
        statics="decoupled",
    )
    train = sample_workspace(robot, N_TRAIN, seed=TRAIN_SEED, **common)
    check = sample_workspace(robot, N_CHECK, seed=CHECK_SEED, **common)
    return train.points, train.ik.sag_length, check.points, check.ik.sag_length


def jang() -> None:
    """Jang's 1993 benchmarks with the epochs of his paper (figures for paper-reproduction.md)."""
    print("\n== Jang 1993 benchmarks (gbell MFs, MATLAB defaults: initial step 0.01)")
    X, y = sinc_surface()
    for method, epochs in (("hybrid", 250), ("lm", 250)):
        start = time.perf_counter()
        model = ANFIS(mfs_per_input=4, method=method, epochs=epochs).fit(X, y)
        print(
            f"Example 1 sinc, 16 rules, {method:6s} {epochs} epochs: training RMSE "
            f"{metrics.rmse(y, model.predict(X)):.5f} ({time.perf_counter() - start:.2f} s)"
        )
    X, y, Xc, yc = three_input()
    for method in ("hybrid", "lm"):
        model = ANFIS(mfs_per_input=2, method=method, epochs=200).fit(X, y)
        print(
            f"Example 2 3-input, 8 rules, {method:6s} 200 epochs: APE training "
            f"{metrics.ape(y, model.predict(X)):.4f} %, checking "
            f"{metrics.ape(yc, model.predict(Xc)):.4f} %"
        )
    X, y, Xc, yc = mackey_glass()
    for method in ("hybrid", "lm"):
        model = ANFIS(mfs_per_input=2, method=method, epochs=500).fit(X, y, X_check=Xc, y_check=yc)
        print(
            f"Example 4 Mackey-Glass, 16 rules, {method:6s} 500 epochs: NDEI training "
            f"{metrics.ndei(y, model.predict(X)):.4f}, checking "
            f"{metrics.ndei(yc, model.predict(Xc)):.4f} (kept epoch "
            f"{int(model.history_.best_epoch[0])})"
        )


def step_size_sweep(X: np.ndarray, Y: np.ndarray, Xc: np.ndarray, Yc: np.ndarray) -> None:
    """Sensitivity to the initial step size (chosen on the checking data: not independent)."""
    for step in (0.01, 0.1, 0.3, 1.0):
        model = ANFIS(mfs_per_input=3, mf_type="gauss", epochs=EPOCHS, initial_step_size=step)
        pred = model.fit(X, Y, X_check=Xc, y_check=Yc).predict(Xc)
        print(
            f"  initial_step_size {step:4}: check RMSE mm {_mm(metrics.rmse(Yc, pred))}   "
            f"r {_r(metrics.pearson_r(Yc, pred))}"
        )


def jumpiness(X: np.ndarray, Y: np.ndarray, threshold: float = 0.005) -> np.ndarray:
    """Per cable, the fraction of training points whose nearest neighbour's sag differs by more
    than ``threshold`` (m): a measure of the tension jumps a smooth model cannot follow."""
    from scipy.spatial import cKDTree

    _, index = cKDTree(X).query(X, k=2)
    return np.asarray((np.abs(Y - Y[index[:, 1]]) > threshold).mean(axis=0))


def levenberg_marquardt(X: np.ndarray, Y: np.ndarray, Xc: np.ndarray, Yc: np.ndarray) -> None:
    """The seed paper's training option: Levenberg–Marquardt (variable projection), 27 rules."""
    for epochs in (20, EPOCHS):
        model = ANFIS(mfs_per_input=3, mf_type="gauss", method="lm", epochs=epochs)
        start = time.perf_counter()
        model.fit(X, Y, X_check=Xc, y_check=Yc)
        seconds = time.perf_counter() - start
        pred = model.predict(Xc)
        print(
            f"  lm {epochs:3d} epochs: train s {seconds:.3f}   check RMSE mm "
            f"{_mm(metrics.rmse(Yc, pred))}   r {_r(metrics.pearson_r(Yc, pred))}   "
            f"kept epochs {model.history_.best_epoch.tolist()}"
        )


def rules_sweep(X: np.ndarray, Y: np.ndarray, Xc: np.ndarray, Yc: np.ndarray) -> None:
    """Beyond the paper's 27 rules: training and checking r with 3 to 6 MFs per input."""
    for mfs in (3, 4, 5, 6):
        model = ANFIS(mfs_per_input=mfs, mf_type="gauss", epochs=EPOCHS, initial_step_size=0.3)
        model.fit(X, Y, X_check=Xc, y_check=Yc)
        print(
            f"  {mfs} MFs/input ({mfs**3} rules), initial step 0.3: train r "
            f"{_r(metrics.pearson_r(Y, model.predict(X)))}   check r "
            f"{_r(metrics.pearson_r(Yc, model.predict(Xc)))}   check RMSE mm "
            f"{_mm(metrics.rmse(Yc, model.predict(Xc)))}"
        )


def ours(
    X: np.ndarray, Y: np.ndarray, Xc: np.ndarray, Yc: np.ndarray, repeats: int
) -> tuple[list[float], np.ndarray, ANFIS]:
    """Training seconds of each repeat, checking predictions (1001, 4), the model."""
    times, cpu = [], []
    model = ANFIS(mfs_per_input=3, mf_type="gauss", method="hybrid", epochs=EPOCHS)
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        model.fit(X, Y, X_check=Xc, y_check=Yc)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    print(f"cdpr.anfis     CPU s per fit: {', '.join(f'{t:.3f}' for t in cpu)}")
    return times, model.predict(Xc), model


def baseline(X: np.ndarray, Y: np.ndarray, Xc: np.ndarray) -> tuple[float, np.ndarray]:
    """anfis-toolbox: one hybrid regressor per cable; seconds for all four, predictions."""
    from anfis_toolbox import ANFISRegressor

    predictions = []
    start, start_cpu = time.perf_counter(), time.process_time()
    with threadpool_limits(1, user_api="blas"):
        for cable in range(Y.shape[1]):
            regressor = ANFISRegressor(
                n_mfs=3,
                mf_type="gaussian",
                optimizer="hybrid",
                epochs=EPOCHS,
                learning_rate=0.01,
                random_state=0,
            )
            regressor.fit(X, Y[:, cable])
            predictions.append(regressor.predict(Xc))
    seconds = time.perf_counter() - start
    print(f"anfis-toolbox  CPU s: {time.process_time() - start_cpu:.3f}")
    return seconds, np.column_stack(predictions)


def _best_per_pose(call, poses: np.ndarray, budget: float = 1.0) -> float:
    """Best microseconds per pose of ``call(poses)``, repeated for about ``budget`` seconds
    (at least 3 times)."""
    start = time.perf_counter()
    call(poses)
    once = max(time.perf_counter() - start, 1e-7)
    repeats = max(3, min(20_000, int(budget / once)))
    best = np.inf
    for _ in range(3):
        inner = max(1, repeats // 3)
        start = time.perf_counter()
        for _ in range(inner):
            call(poses)
        best = min(best, (time.perf_counter() - start) / inner)
    return 1e6 * best / len(poses)


def prediction_speed(model: ANFIS) -> None:
    """``ANFIS.predict`` against the exact decoupled IK on the same poses, and the general
    kernel (``engine.evaluate``, what ``predict`` ran before issue 12)."""
    robot = presets.paper()
    poses = sample_workspace(robot, 100_000, seed=3, sampling="uniform").points
    print("\n== prediction vs the exact IK (paper robot, 4 cables, 27 rules gauss), us per pose")

    def general(X: np.ndarray) -> np.ndarray:
        return engine.evaluate(model._family, model.premise_, model.rules_, model.consequents_, X)

    got = model.predict(poses)
    expected = general(poses).T
    print(
        f"  predict vs the general kernel: max relative difference "
        f"{float(np.max(np.abs(got - expected)) / np.max(np.abs(expected))):.1e}"
    )
    for n in (1, 100, 100_000):
        X = poses[:n]
        ik = _best_per_pose(lambda P: inverse_kinematics(robot, P), X)
        fast = _best_per_pose(model.predict, X)
        before = _best_per_pose(general, X)
        print(
            f"  {n:>7,} poses: exact IK {ik:9.3f}   predict {fast:8.3f}   general kernel "
            f"{before:8.3f}   IK / predict {ik / fast:6.1f}x   general / predict "
            f"{before / fast:5.1f}x"
        )


def _fit_child(path: str, epochs: int) -> None:
    """In a fresh process: fit 27 rules x 4 cables on the points saved at ``path``; print JSON
    figures (the peak RSS is of this process: the data as loaded and the fit)."""
    with np.load(path) as data:
        X, Y = data["X"], data["Y"]
    before = _high_water()
    start = time.perf_counter()
    ANFIS(mfs_per_input=3, mf_type="gauss", epochs=epochs).fit(X, Y)
    seconds = time.perf_counter() - start
    rss = _high_water()
    tracemalloc.start()
    ANFIS(mfs_per_input=3, mf_type="gauss", epochs=2).fit(X, Y)
    _, traced = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(
        json.dumps(
            {
                "rows": len(X),
                "epochs": epochs,
                "seconds": seconds,
                "rss_rise": rss - before,
                "rss": rss,
                "traced": traced,
            }
        )
    )


def _high_water() -> int:
    """This process's peak resident set, bytes: VmHWM (getrusage's ru_maxrss keeps the parent's
    peak across fork and exec, so it would show the parent's data generation)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return 1024 * int(line.split()[1])
    return 1024 * resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def fit_scaling(big: bool, epochs: int) -> None:
    """Fit time and peak memory against the rows, each size in a fresh process."""
    print(
        f"\n== fit in blocks: 27 rules gauss, 4 cables, hybrid, {epochs} epochs "
        f"({training.BLOCK_BYTES // 1024**2} MiB blocks), fresh process per size; traced "
        f"peak: numpy's allocations during a 2-epoch fit; RSS: the process's peak"
    )
    robot = presets.paper()
    per_row_epoch = []
    with tempfile.TemporaryDirectory() as folder:
        for rows in (4_000, 100_000, *((1_000_000,) if big else ())):
            data = sample_workspace(robot, rows, seed=TRAIN_SEED, sampling="uniform")
            path = os.path.join(folder, f"{rows}.npz")
            np.savez(path, X=data.points, Y=data.ik.sag_length)
            del data
            out = subprocess.run(
                [sys.executable, __file__, "--fit-child", path, str(epochs)],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
            result = json.loads(out.strip().splitlines()[-1])
            per = 1e6 * result["seconds"] / (result["rows"] * epochs)
            per_row_epoch.append(per)
            print(
                f"  {result['rows']:>9,} rows: fit {result['seconds']:8.2f} s ({per:.2f} us "
                f"per row and epoch)   traced peak {result['traced'] / 1e6:7.1f} MB   peak "
                f"RSS {result['rss'] / 1e6:7.1f} MB (rise during the fit "
                f"{result['rss_rise'] / 1e6:6.1f} MB)"
            )
    print(
        f"  time per row and epoch, largest / 100,000 rows: "
        f"{per_row_epoch[-1] / per_row_epoch[1]:.2f} (1.0 = linear in the rows; up to "
        f"{training.block_rows(4, [3, 3, 3], 2):,} rows are one block, which needs no second "
        f"pass, and 4,000 rows pay the fixed costs of a short fit)"
    )


@contextlib.contextmanager
def _busy_core() -> Iterator[None]:
    """A CPU-bound process (a pure-Python loop, one core) for the duration."""
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        yield
    finally:
        busy.kill()
        busy.wait()


def fit_under_load(repeats: int) -> None:
    """The paper's fit idle and beside a busy process, with and without the library's pin."""
    X, Y, Xc, Yc = dataset("lp")

    def timed() -> float:
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            ANFIS(mfs_per_input=3, mf_type="gauss", epochs=EPOCHS).fit(X, Y, X_check=Xc, y_check=Yc)
            times.append(time.perf_counter() - start)
        return statistics.median(times)

    print(
        f"\n== the paper's fit ({N_TRAIN} rows, {EPOCHS} epochs) idle and beside a CPU-bound "
        f"process, median of {repeats}"
    )
    idle = timed()
    with _busy_core():
        loaded = timed()
    unpinned = threadpool_limits(os.cpu_count() or 1, user_api="blas")
    try:
        with mock.patch.object(training, "single_blas_thread", contextlib.nullcontext):
            idle_free = timed()
            with _busy_core():
                loaded_free = timed()
    finally:
        unpinned.restore_original_limits()
    print(
        f"  BLAS pinned by cdpr.anfis (1 thread): idle {idle:.3f} s, loaded {loaded:.3f} s, "
        f"loaded / idle {loaded / idle:.2f}"
    )
    print(
        f"  without the pin ({os.cpu_count()} BLAS threads): idle {idle_free:.3f} s, loaded "
        f"{loaded_free:.3f} s, loaded / idle {loaded_free / idle_free:.2f}"
    )


def _mm(values: float | np.ndarray) -> str:
    return " ".join(f"{1e3 * v:6.3f}" for v in np.atleast_1d(values))


def _r(values: float | np.ndarray) -> str:
    return " ".join(f"{v:6.4f}" for v in np.atleast_1d(values))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="cdpr.anfis fits per case")
    parser.add_argument("--skip-baseline", action="store_true", help="skip anfis-toolbox")
    parser.add_argument("--jang-only", action="store_true", help="only Jang's benchmarks")
    parser.add_argument(
        "--rules-sweep", action="store_true", help="only the 27..216-rule sweep on lp data (slow)"
    )
    parser.add_argument(
        "--speed-only",
        action="store_true",
        help="only issue 12's figures: prediction, fit scaling, fit under load",
    )
    parser.add_argument("--big", action="store_true", help="also fit 1,000,000 rows")
    parser.add_argument("--scaling-only", action="store_true", help="only the fit scaling")
    parser.add_argument(
        "--scaling-epochs", type=int, default=10, help="epochs of the fit-scaling runs (default 10)"
    )
    parser.add_argument("--fit-child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.fit_child:
        _fit_child(args.fit_child[0], int(args.fit_child[1]))
        return
    print(f"machine: {machine()}")
    if args.scaling_only:
        fit_scaling(args.big, args.scaling_epochs)
        print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        return
    if args.speed_only:
        X, Y, Xc, Yc = dataset("lp")
        fitted = ANFIS(mfs_per_input=3, mf_type="gauss", epochs=EPOCHS).fit(
            X, Y, X_check=Xc, y_check=Yc
        )
        prediction_speed(fitted)
        fit_under_load(args.repeats)
        fit_scaling(args.big, args.scaling_epochs)
        print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        return
    if args.rules_sweep:
        print("\n== tension_method=lp, more rules than the paper")
        rules_sweep(*dataset("lp"))
        return
    jang()
    if args.jang_only:
        return
    print(
        f"setting: paper robot, {N_TRAIN} train / {N_CHECK} check, 27 rules gauss, "
        f"{EPOCHS} epochs hybrid; sag errors in mm"
    )
    model = None
    for tension_method in ("lp", "min_norm"):
        X, Y, Xc, Yc = dataset(tension_method)
        print(f"\n== tension_method={tension_method}")
        print(
            "nearest-neighbour sag jumps > 5 mm, fraction of points per cable: "
            + " ".join(f"{v:.3f}" for v in jumpiness(X, Y))
        )
        times, pred, model = ours(X, Y, Xc, Yc, args.repeats)
        rmse, r = metrics.rmse(Yc, pred), metrics.pearson_r(Yc, pred)
        median = statistics.median(times)
        print(
            f"cdpr.anfis     train s: median {median:.3f} (runs "
            f"{', '.join(f'{t:.3f}' for t in times)}) for all four cables"
        )
        print(
            f"cdpr.anfis     check RMSE mm: {_mm(rmse)}   r: {_r(r)}   "
            f"kept epochs {model.history_.best_epoch.tolist()}"
        )
        if not args.skip_baseline:
            seconds, base_pred = baseline(X, Y, Xc)
            base_rmse = np.atleast_1d(metrics.rmse(Yc, base_pred))
            base_r = np.atleast_1d(metrics.pearson_r(Yc, base_pred))
            print(f"anfis-toolbox  train s: {seconds:.3f} for all four cables")
            print(f"anfis-toolbox  check RMSE mm: {_mm(base_rmse)}   r: {_r(base_r)}")
            print(
                f"speed ratio (anfis-toolbox / cdpr.anfis median): {seconds / median:.1f}x; "
                f"cdpr RMSE <= toolbox on all cables: "
                f"{bool(np.all(np.atleast_1d(rmse) <= base_rmse))}"
            )
        print("cdpr.anfis     initial step size sweep (selected on checking data):")
        step_size_sweep(X, Y, Xc, Yc)
        print("cdpr.anfis     Levenberg-Marquardt, the seed paper's training option:")
        levenberg_marquardt(X, Y, Xc, Yc)
    assert model is not None
    prediction_speed(model)
    fit_under_load(args.repeats)
    fit_scaling(args.big, args.scaling_epochs)
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
