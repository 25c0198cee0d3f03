"""Learning rules: Jang's hybrid rule, Levenberg–Marquardt and plain back-propagation.

Every routine trains k independent systems at once (one per output column): arrays carry a
leading output axis and the least-squares problems are solved as one batch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cdpr.anfis import engine, predictor
from cdpr.anfis.least_squares import LeastSquares, NormalEquations
from cdpr.anfis.membership import MembershipFamily, centred_parameters, grid_parameters
from cdpr.anfis.threads import single_blas_thread
from cdpr.types import FloatArray

# Levenberg–Marquardt damping: start, factor on failure / success, trials per epoch.
_LM_INITIAL_DAMPING = 1e-2
_LM_FACTOR = 10.0
_LM_SUCCESS = 10.0
_LM_TRIALS = 6
_LM_CONVERGED_DAMPING = 1e10
# Smallest width a membership function may shrink to, relative to its input's range.
_MIN_RELATIVE_WIDTH = 1e-6
_MIN_BELL_SLOPE = 1e-3
# Relative error change below which Jang's step-size rule sees no change (rounding noise).
_FLAT = 1e-9


@dataclass
class TrainingHistory:
    """Per-epoch record of a fit, k outputs per row.

    Attributes
    ----------
    train_rmse : (n_epochs, k) array, training RMSE after the epoch's least-squares pass.
    check_rmse : (n_epochs, k) array, checking RMSE of the same parameters, or None.
    step_size : (n_epochs, k) array, the step size used by the epoch's gradient step
        (the damping factor for ``lm``).
    best_epoch : (k,) int array, the epoch whose parameters the model kept (0-based).
    """

    _train: list[FloatArray] = field(default_factory=list)
    _check: list[FloatArray] = field(default_factory=list)
    _step: list[FloatArray] = field(default_factory=list)
    best_epoch: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def n_epochs(self) -> int:
        """Number of epochs recorded."""
        return len(self._train)

    @property
    def train_rmse(self) -> FloatArray:
        """(n_epochs, k) training RMSE."""
        return np.array(self._train)

    @property
    def check_rmse(self) -> FloatArray | None:
        """(n_epochs, k) checking RMSE, None without checking data."""
        return np.array(self._check) if self._check else None

    @property
    def step_size(self) -> FloatArray:
        """(n_epochs, k) step size per epoch."""
        return np.array(self._step)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready lists."""
        check = self.check_rmse
        return {
            "train_rmse": self.train_rmse.tolist(),
            "check_rmse": None if check is None else check.tolist(),
            "step_size": self.step_size.tolist(),
            "best_epoch": self.best_epoch.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainingHistory:
        """Inverse of :meth:`to_dict`."""
        check = data.get("check_rmse")
        return cls(
            _train=[np.array(r, dtype=float) for r in data["train_rmse"]],
            _check=[] if check is None else [np.array(r, dtype=float) for r in check],
            _step=[np.array(r, dtype=float) for r in data["step_size"]],
            best_epoch=np.array(data["best_epoch"], dtype=np.int64),
        )


def next_step_size(
    errors: FloatArray, step: FloatArray, increase_rate: float, decrease_rate: float
) -> FloatArray:
    """Jang's step-size rule from the error history.

    Up by ``increase_rate`` after four consecutive reductions; down by ``decrease_rate`` after
    two consecutive combinations of an increase followed by a reduction (up, down, up, down).

    A change smaller than ``_FLAT`` times the error counts as neither: the rule acts on the sign
    of tiny differences, and without this band rounding noise (summation order depends on memory
    alignment) could flip a decision and send otherwise identical runs down different paths.

    Parameters
    ----------
    errors : (n_epochs, k) error history, the current epoch last.
    step : (k,) current step sizes.
    """
    if errors.shape[0] < 5:
        return step
    recent = errors[-5:]
    change = np.diff(recent, axis=0)
    band = _FLAT * np.abs(recent[:-1])
    falling = change < -band
    rising = change > band
    four_reductions = falling.all(axis=0)
    alternating = rising[0] & falling[1] & rising[2] & falling[3]
    factor = np.where(four_reductions, increase_rate, np.where(alternating, decrease_rate, 1.0))
    return np.asarray(step * factor)


def initial_premise(
    family: MembershipFamily,
    X: FloatArray,
    n_mfs: list[int],
    n_outputs: int,
    *,
    init: str,
    seed: int | None,
) -> list[FloatArray]:
    """Premise parameters before training, the same for every output.

    ``grid`` spaces the functions evenly over each input's range (MATLAB's grid partition);
    ``fcm`` places them at fuzzy c-means centres of each input (scikit-fuzzy's ``cmeans``) with
    widths from each cluster's fuzzy spread.

    Returns
    -------
    list of d (k, M_j, n_params) arrays.
    """
    premise: list[FloatArray] = []
    for j, m in enumerate(n_mfs):
        x = X[:, j]
        low, high = float(x.min()), float(x.max())
        if init == "grid":
            params = grid_parameters(family.name, low, high, m)
        else:
            params = _fcm_parameters(family, x, m, seed)
        premise.append(np.repeat(params[None], n_outputs, axis=0))
    return premise


def _fcm_parameters(
    family: MembershipFamily, x: FloatArray, m: int, seed: int | None
) -> FloatArray:
    import skfuzzy

    centres, u, *_ = skfuzzy.cmeans(x[None, :], m, 2.0, error=1e-6, maxiter=500, seed=seed)
    centres = centres[:, 0]
    weights = u**2
    spread = np.sqrt((weights * (x[None, :] - centres[:, None]) ** 2).sum(1) / weights.sum(1))
    order = np.argsort(centres)
    span = float(x.max() - x.min())
    half_widths = np.maximum(spread[order] * np.sqrt(2.0 * np.log(2.0)), 1e-3 * span)
    return centred_parameters(family.name, centres[order], half_widths)


def clip_widths(family: MembershipFamily, premise: list[FloatArray], spans: FloatArray) -> None:
    """Keep widths (and bell slopes) positive, in place, so that no function collapses."""
    for j, params in enumerate(premise):
        for w in family.width_indices:
            params[..., w] = np.maximum(np.abs(params[..., w]), _MIN_RELATIVE_WIDTH * spans[j])
        if family.name == "gbell":
            params[..., 1] = np.maximum(params[..., 1], _MIN_BELL_SLOPE)


@dataclass
class Problem:
    """Everything fixed during one fit."""

    family: MembershipFamily
    rules: NDArray[np.int64]
    n_mfs: list[int]
    X: FloatArray
    Y: FloatArray  # (k, n)
    X_check: FloatArray | None
    Y_check: FloatArray | None  # (k, n_check)
    spans: FloatArray
    lse: LeastSquares
    block_rows: int = 0  # rows per block; 0: :func:`block_rows` decides

    def blocks(self) -> list[slice]:
        """The training rows, block by block."""
        n = self.X.shape[0]
        size = self.block_rows or block_rows(self.Y.shape[0], self.n_mfs, self.family.n_params)
        return [slice(start, min(start + size, n)) for start in range(0, n, size)]


@dataclass
class Settings:
    """Learning hyper-parameters, already validated."""

    method: str
    epochs: int
    error_goal: float
    initial_step_size: float
    step_size_decrease_rate: float
    step_size_increase_rate: float


Callback = Callable[[int, TrainingHistory], Any]

# Bytes of one block's arrays: the paper's 3,998 rows (27 rules, 4 outputs) are one block.
BLOCK_BYTES = 64 * 1024**2
MIN_BLOCK_ROWS = 256


def row_bytes(n_outputs: int, n_mfs: list[int], n_params: int) -> int:
    """Bytes per row of one block's arrays (at most, over the methods): per output, the
    normalised firing strengths, rule outputs, one grid contraction and the (inputs + 1) rules
    of the design matrix; memberships, their derivatives and the Jacobian per function."""
    rules = int(np.prod(n_mfs))
    return 8 * n_outputs * (rules * (len(n_mfs) + 5) + sum(n_mfs) * (3 * n_params + 6))


def block_rows(n_outputs: int, n_mfs: list[int], n_params: int) -> int:
    """Rows per block so that one block's arrays stay under :data:`BLOCK_BYTES`."""
    return max(MIN_BLOCK_ROWS, BLOCK_BYTES // row_bytes(n_outputs, n_mfs, n_params))


def _sse(pred: FloatArray, target: FloatArray) -> FloatArray:
    return np.asarray(np.sum((pred - target) ** 2, axis=1))


@dataclass
class _Pass:
    """What one pass over the training blocks gathers at given premise and consequents."""

    sse: FloatArray  # (k,) squared error
    grads: list[FloatArray] | None = None  # d (k, M_j, n_params), gradient of the SSE
    grad_c: FloatArray | None = None  # (k, R, d + 1), gradient in the consequents
    dj: FloatArray | None = None  # (k, size, P) A^T J^T (Levenberg–Marquardt)
    # The only block's Jacobian (k, P, m), design (k, size, m) and residual (k, m).
    single: tuple[FloatArray, FloatArray, FloatArray] | None = None


def _stacked(jac: list[FloatArray]) -> FloatArray:
    """The Jacobian as one (k, P, m) array, parameters ordered as in engine.flatten (input,
    function, parameter)."""
    k = jac[0].shape[1]
    return np.concatenate(
        [j.transpose(1, 2, 0, 3).reshape(k, -1, j.shape[-1]) for j in jac], axis=1
    )


def _projected_products(
    problem: Problem,
    premise: list[FloatArray],
    consequents: FloatArray,
    terms: _Pass,
    coefficients: FloatArray,
    blocks: list[slice],
    scratch: engine.Scratch,
) -> tuple[FloatArray, FloatArray]:
    """J_p J_p^T (k, P, P) and J_p r (k, P) of the variable-projection Jacobian
    J_p = J - K^T A^T, block by block (the only block's arrays are reused)."""
    k_t = coefficients.transpose(0, 2, 1)
    jtj: FloatArray | None = None
    jtr: FloatArray | None = None
    for rows in blocks:
        if terms.single is not None:
            J, design_t, residual = terms.single
        else:
            X = problem.X[rows]
            firing = engine.fire(problem.family, premise, X, with_grad=True, scratch=scratch)
            rule_out = engine.rule_outputs(consequents, X, scratch)
            pred = engine.weighted_sum(firing.normalized, rule_out)
            residual = problem.Y[:, rows] - pred
            J = _stacked(engine.output_jacobian(firing, rule_out, pred))
            design_t = problem.lse.design(firing.normalized, X)
        projected = J - np.matmul(k_t, design_t)
        block_jtj = np.matmul(projected, projected.transpose(0, 2, 1))
        block_jtr = np.matmul(projected, residual[..., None])[..., 0]
        jtj = block_jtj if jtj is None else jtj + block_jtj
        jtr = block_jtr if jtr is None else jtr + block_jtr
    assert jtj is not None and jtr is not None
    return jtj, jtr


def _solve_consequents(
    problem: Problem,
    premise: list[FloatArray],
    blocks: list[slice],
    scratch: engine.Scratch,
    *,
    with_grad: bool,
) -> tuple[FloatArray, NormalEquations, engine.Firing | None]:
    """Least-squares consequents (k, R, d + 1) at ``premise``, their normal equations, and the
    firing of the only block when there is one (reused by the pass that follows).

    The normal equations are summed over the blocks, solved, and the solution refined once
    from the residual A^T (y - A theta), summed in a second pass (with one block, from the
    design matrix at hand)."""
    k, d = problem.Y.shape[0], problem.X.shape[1]
    normal = problem.lse.normal_equations(k, problem.rules.shape[0], d)
    single = len(blocks) == 1
    firing = None
    design_t = None
    for rows in blocks:
        X = problem.X[rows]
        firing = engine.fire(
            problem.family, premise, X, with_grad=with_grad and single, scratch=scratch
        )
        design_t = problem.lse.design(firing.normalized, X)
        normal.add(design_t, problem.Y[:, rows])
    theta = normal.solve()
    if single:
        assert design_t is not None
        product = normal.residual_product(design_t, problem.Y, theta)
    else:
        product = np.zeros_like(theta)
        for rows in blocks:
            X = problem.X[rows]
            normalized = engine.fire(problem.family, premise, X, scratch=scratch).normalized
            product += normal.residual_product(
                problem.lse.design(normalized, X), problem.Y[:, rows], theta
            )
    return normal.refine(theta, product), normal, firing if single else None


def _pass(
    problem: Problem,
    premise: list[FloatArray],
    consequents: FloatArray,
    blocks: list[slice],
    scratch: engine.Scratch,
    *,
    method: str | None,
    firing: engine.Firing | None = None,
) -> _Pass:
    """Squared error at ``premise`` and ``consequents`` and, for ``method``, the terms of its
    step (None: the error only), accumulated block by block."""
    k = problem.Y.shape[0]
    result = _Pass(sse=np.zeros(k))
    for rows in blocks:
        X, Y = problem.X[rows], problem.Y[:, rows]
        if firing is None or len(blocks) > 1:
            firing = engine.fire(
                problem.family, premise, X, with_grad=method is not None, scratch=scratch
            )
        rule_out = engine.rule_outputs(consequents, X, scratch)
        pred = engine.weighted_sum(firing.normalized, rule_out)
        residual = Y - pred
        result.sse += np.einsum("kn,kn->k", residual, residual)
        if method is None:
            continue
        jac = engine.output_jacobian(firing, rule_out, pred)
        if method == "lm":
            J = _stacked(jac)
            design_t = problem.lse.design(firing.normalized, X)
            dj = np.matmul(design_t, J.transpose(0, 2, 1))
            result.dj = dj if result.dj is None else result.dj + dj
            if len(blocks) == 1:
                result.single = (J, design_t, residual)
            continue
        weight = -2.0 * residual
        grads = [np.einsum("kn,pkmn->kmp", weight, J) for J in jac]
        if result.grads is None:
            result.grads = grads
        else:
            for total, g in zip(result.grads, grads, strict=True):
                total += g
        if method == "backprop":
            augmented = np.column_stack([X, np.ones(X.shape[0])])
            grad_c = np.matmul(firing.normalized * weight[:, None, :], augmented)
            result.grad_c = grad_c if result.grad_c is None else result.grad_c + grad_c
    return result


def _check_sse(
    problem: Problem, premise: list[FloatArray], consequents: FloatArray, rows: int
) -> FloatArray:
    """Squared error (k,) on the checking data, in blocks of ``rows``."""
    assert problem.X_check is not None and problem.Y_check is not None
    model = predictor.Predictor(problem.family, premise, problem.rules, consequents)
    sse = np.zeros(problem.Y_check.shape[0])
    for start in range(0, problem.X_check.shape[0], rows):
        block = slice(start, start + rows)
        sse += _sse(model(problem.X_check[block]), problem.Y_check[:, block])
    return sse


def train(
    problem: Problem,
    settings: Settings,
    premise: list[FloatArray],
    callback: Callback | None = None,
) -> tuple[list[FloatArray], FloatArray, TrainingHistory]:
    """Run the epochs; return the kept premise, consequents (k, R, d + 1) and the history.

    Kept parameters are those at the smallest checking RMSE when checking data are given,
    else at the smallest training RMSE (both as MATLAB's ``anfis``), chosen per output.

    Every pass over the data runs block by block (:meth:`Problem.blocks`), BLAS on one thread
    (:func:`cdpr.anfis.threads.single_blas_thread`).
    """
    with single_blas_thread():
        return _train(problem, settings, premise, callback)


def _train(
    problem: Problem,
    settings: Settings,
    premise: list[FloatArray],
    callback: Callback | None,
) -> tuple[list[FloatArray], FloatArray, TrainingHistory]:
    k, n = problem.Y.shape
    blocks = problem.blocks()
    history = TrainingHistory()
    step = np.full(k, settings.initial_step_size)
    if settings.method == "lm":
        step = np.full(k, _LM_INITIAL_DAMPING)
    active = np.ones(k, dtype=bool)
    best_error = np.full(k, np.inf)
    best_epoch = np.zeros(k, dtype=np.int64)
    best_premise = [p.copy() for p in premise]
    consequents = np.zeros((k, problem.rules.shape[0], problem.X.shape[1] + 1))
    best_consequents = consequents.copy()

    scratch = engine.Scratch()
    for epoch in range(settings.epochs):
        last = epoch == settings.epochs - 1
        firing = normal = None
        if settings.method != "backprop":
            consequents, normal, firing = _solve_consequents(
                problem, premise, blocks, scratch, with_grad=not last
            )
        terms = _pass(
            problem,
            premise,
            consequents,
            blocks,
            scratch,
            method=None if last else settings.method,
            firing=firing,
        )
        train_rmse = np.sqrt(terms.sse / n)
        history._train.append(train_rmse)
        score = train_rmse
        if problem.X_check is not None and problem.Y_check is not None:
            rows = blocks[0].stop - blocks[0].start
            score = np.sqrt(
                _check_sse(problem, premise, consequents, rows) / problem.X_check.shape[0]
            )
            history._check.append(score)
        improved = score < best_error
        best_error = np.where(improved, score, best_error)
        best_epoch = np.where(improved, epoch, best_epoch)
        for j, p in enumerate(premise):
            best_premise[j][improved] = p[improved]
        best_consequents[improved] = consequents[improved]

        if settings.method != "lm":
            step = next_step_size(
                history.train_rmse,
                step,
                settings.step_size_increase_rate,
                settings.step_size_decrease_rate,
            )
        history._step.append(step.copy())
        history.best_epoch = best_epoch.copy()
        active &= train_rmse > settings.error_goal
        if callback is not None and callback(epoch, history) is False:
            break
        if not active.any() or last:
            break

        if settings.method == "lm":
            assert normal is not None
            step = _levenberg_marquardt_step(
                problem,
                premise,
                consequents,
                terms,
                normal,
                train_rmse,
                step,
                active,
                blocks,
                scratch,
            )
            # A damping this large means no step lowers the error any more: converged.
            active &= step < _LM_CONVERGED_DAMPING
        else:
            consequents = _gradient_step(
                premise, consequents, terms, step, active, settings.method == "backprop"
            )
        clip_widths(problem.family, premise, problem.spans)

    history.best_epoch = best_epoch
    return best_premise, best_consequents, history


def _gradient_step(
    premise: list[FloatArray],
    consequents: FloatArray,
    terms: _Pass,
    step: FloatArray,
    active: NDArray[np.bool_],
    with_consequents: bool,
) -> FloatArray:
    """Jang's gradient step: move each system's parameters a distance ``step`` downhill."""
    grads = terms.grads
    assert grads is not None
    flat = engine.flatten(grads)
    if with_consequents:
        assert terms.grad_c is not None
        grad_c = terms.grad_c
        flat = np.concatenate([flat, grad_c.reshape(grad_c.shape[0], -1)], axis=1)
    norm = np.linalg.norm(flat, axis=1)
    scale = np.where(active & (norm > 0), step / np.where(norm > 0, norm, 1.0), 0.0)
    for p, g in zip(premise, grads, strict=True):
        p -= scale[:, None, None] * g
    if with_consequents:
        return np.asarray(consequents - scale[:, None, None] * grad_c)
    return consequents


def _levenberg_marquardt_step(
    problem: Problem,
    premise: list[FloatArray],
    consequents: FloatArray,
    terms: _Pass,
    normal: NormalEquations,
    current_rmse: FloatArray,
    damping: FloatArray,
    active: NDArray[np.bool_],
    blocks: list[slice],
    scratch: engine.Scratch,
) -> FloatArray:
    """One Levenberg–Marquardt step on the premise, consequents re-solved at each trial point.

    The Jacobian is the variable-projection one (Kaufman): the fixed-consequent derivatives J
    with their component along the consequents' design matrix A removed,
    J_p = J - K^T A^T with K = (A^T A + ridge)^-1 A^T J^T. K needs A^T J^T summed over every
    block (:func:`_pass`), then J_p J_p^T and J_p r are summed in a second pass
    (:func:`_projected_products`; with one block, from the arrays already computed).

    Accepts a trial per output only if it lowers the training error; damping is divided by 10 on
    success and multiplied by 10 on failure. Returns the new damping (k,).
    """
    assert terms.dj is not None
    coefficients = normal.solve_system(terms.dj)  # K, (k, size, P)
    jtj, jtr = _projected_products(
        problem, premise, consequents, terms, coefficients, blocks, scratch
    )
    n = problem.X.shape[0]
    floor = 1e-12 * (1.0 + np.trace(jtj, axis1=1, axis2=2))
    diag = np.maximum(np.diagonal(jtj, axis1=1, axis2=2), floor[:, None])
    start = engine.flatten(premise)
    pending = active.copy()
    for _ in range(_LM_TRIALS):
        system = jtj + (damping[:, None] * diag)[:, :, None] * np.eye(diag.shape[1])
        delta = np.linalg.solve(system, jtr[..., None])[..., 0]
        trial = engine.unflatten(start + np.where(pending[:, None], delta, 0.0), premise)
        clip_widths(problem.family, trial, problem.spans)
        consequents, _, firing = _solve_consequents(
            problem, trial, blocks, scratch, with_grad=False
        )
        sse = _pass(problem, trial, consequents, blocks, scratch, method=None, firing=firing).sse
        better = pending & (np.sqrt(sse / n) < current_rmse)
        for p, t in zip(premise, trial, strict=True):
            p[better] = t[better]
        damping = np.where(better, damping / _LM_SUCCESS, damping)
        pending &= ~better
        damping = np.where(pending, damping * _LM_FACTOR, damping)
        if not pending.any():
            break
    return np.asarray(np.clip(damping, 1e-12, 1e12))
