"""The ANFIS estimator: hyper-parameters, fit, predict and a JSON-safe dictionary form."""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr.anfis import engine, fis_text, predictor, training
from cdpr.anfis.least_squares import LeastSquares
from cdpr.anfis.membership import MF_TYPES, get_family
from cdpr.anfis.rule_base import RuleBase
from cdpr.anfis.targets import HorizontalForce
from cdpr.types import FloatArray

FORMAT = "cdpr.anfis/1"
# The names of a pose's numbers: what a platform surrogate's inputs are called.
POSE_INPUTS = ("x", "y", "z", "roll", "pitch", "yaw")
INITS = ("grid", "fcm")
METHODS = ("hybrid", "lm", "backprop")

# Hyper-parameter constraints, written once: (kind, lower, upper, lower inclusive).
_NUMERIC: dict[str, tuple[type, float | None, float | None, bool]] = {
    "epochs": (int, 1, None, True),
    "error_goal": (float, 0.0, None, True),
    "initial_step_size": (float, 0.0, None, False),
    "step_size_decrease_rate": (float, 0.0, 1.0, False),
    "step_size_increase_rate": (float, 1.0, None, True),
    "lse_regularization": (float, 0.0, None, True),
}
_CHOICES: dict[str, tuple[str, ...]] = {"mf_type": MF_TYPES, "init": INITS, "method": METHODS}


def _check_numeric(name: str, value: Any) -> None:
    kind, low, high, inclusive = _NUMERIC[name]
    is_bool = isinstance(value, bool | np.bool_)
    if kind is int and (is_bool or not isinstance(value, numbers.Integral)):
        raise ValueError(f"`{name}` must be an integer, got {value!r}")
    if kind is float and (is_bool or not isinstance(value, numbers.Real)):
        raise ValueError(f"`{name}` must be a real number, got {value!r}")
    if not np.isfinite(float(value)):
        raise ValueError(f"`{name}` must be finite, got {value!r}")
    if low is not None and (value < low if inclusive else value <= low):
        raise ValueError(f"`{name}` must be {'>=' if inclusive else '>'} {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"`{name}` must be <= {high}, got {value!r}")


class ANFIS:
    """First-order Sugeno adaptive neuro-fuzzy inference system (Jang 1993), k outputs at once.

    Each output column of ``y`` gets its own independent system (the seed paper's parallel ANFIS)
    with the same structure; all are trained together in batched array operations. The rule base
    is the grid partition: every combination of one membership function per input.

    Parameters
    ----------
    mfs_per_input : int or sequence of int, default 3
        Membership functions per input (>= 2).
    mf_type : {"gbell", "gauss", "gauss2"}, default "gbell"
        Membership family (scikit-fuzzy's / MATLAB's gbellmf, gaussmf, gauss2mf).
    init : {"grid", "fcm"}, default "grid"
        Evenly spaced functions over each input's range, or fuzzy c-means centres per input.
    method : {"hybrid", "lm", "backprop"}, default "hybrid"
        Jang's hybrid rule (least squares for consequents, gradient descent for the premise),
        Levenberg–Marquardt on the premise with least-squares consequents, or gradient descent
        on everything.
    epochs : int, default 10
    error_goal : float, default 0.0
        An output stops learning once its training RMSE is at or below this.
    initial_step_size : float, default 0.01
        Length of the first gradient step in premise-parameter space (Jang's kappa).
    step_size_decrease_rate, step_size_increase_rate : float, default 0.9, 1.1
        Jang's step-size rule factors.
    seed : int or None
        Seed of the fuzzy c-means initialisation.
    lse_regularization : float, default 1e-10
        Relative ridge of the consequent least squares (guards rules that never fire).

    Attributes
    ----------
    premise_ : list of d (k, M_j, n_params) arrays
    consequents_ : (k, R, d + 1) array, rule r output ``consequents_[o, r, :d] @ x + [o, r, d]``
    rules_ : (R, d) int array of membership-function indices
    input_range_ : (d, 2) array, training range of each input
    output_range_ : (k, 2) array, training range of each output
    history_ : TrainingHistory
    n_features_in_, n_outputs_ : int
    target_ : HorizontalForce or None
        What the rule base predicts (:mod:`cdpr.anfis.targets`): None, the outputs themselves
        (a sag model's sag); a :class:`~cdpr.anfis.targets.HorizontalForce`, ln H per cable,
        which :meth:`predict` turns into the sag. Set after :meth:`fit` (``fit`` leaves it
        None), saved by :meth:`to_dict`.
    input_columns_ : tuple of int or None
        A surrogate of a platform robot: which columns of its poses (x, y, z, roll, pitch, yaw)
        the inputs are (:func:`cdpr.surrogate.fit_surrogate` sets it: the position and the
        angles its data vary); None: the first three (x, y, z). Saved by :meth:`to_dict` and
        names the inputs of :meth:`to_fis`.
    """

    target_: HorizontalForce | None = None
    input_columns_: tuple[int, ...] | None = None

    def __init__(
        self,
        mfs_per_input: int | Sequence[int] = 3,
        mf_type: str = "gbell",
        init: str = "grid",
        method: str = "hybrid",
        epochs: int = 10,
        error_goal: float = 0.0,
        initial_step_size: float = 0.01,
        step_size_decrease_rate: float = 0.9,
        step_size_increase_rate: float = 1.1,
        seed: int | None = None,
        lse_regularization: float = 1e-10,
    ) -> None:
        self.mfs_per_input = mfs_per_input
        self.mf_type = mf_type
        self.init = init
        self.method = method
        self.epochs = epochs
        self.error_goal = error_goal
        self.initial_step_size = initial_step_size
        self.step_size_decrease_rate = step_size_decrease_rate
        self.step_size_increase_rate = step_size_increase_rate
        self.seed = seed
        self.lse_regularization = lse_regularization

    # -- hyper-parameters -------------------------------------------------------------------
    def get_params(self) -> dict[str, Any]:
        """Hyper-parameters as a dict (scikit-learn's convention)."""
        names = (
            "mfs_per_input",
            "mf_type",
            "init",
            "method",
            "epochs",
            "error_goal",
            "initial_step_size",
            "step_size_decrease_rate",
            "step_size_increase_rate",
            "seed",
            "lse_regularization",
        )
        params = {name: getattr(self, name) for name in names}
        mfs = self.mfs_per_input
        if not isinstance(mfs, int | np.integer):
            params["mfs_per_input"] = list(mfs)
        return params

    def _json_params(self) -> dict[str, Any]:
        """Validated hyper-parameters as plain Python values (numpy scalars converted)."""
        params = self.get_params()
        for name, value in params.items():
            if isinstance(value, np.generic):
                params[name] = value.item()
        mfs = params["mfs_per_input"]
        params["mfs_per_input"] = int(mfs) if not isinstance(mfs, list) else [int(m) for m in mfs]
        return params

    def _validate(self, n_features: int) -> list[int]:
        for name, choices in _CHOICES.items():
            value = getattr(self, name)
            if value not in choices:
                raise ValueError(f"`{name}` must be one of {list(choices)}, got {value!r}")
        for name in _NUMERIC:
            _check_numeric(name, getattr(self, name))
        if self.seed is not None and not isinstance(self.seed, numbers.Integral):
            raise ValueError(f"`seed` must be an integer or None, got {self.seed!r}")
        mfs = self.mfs_per_input
        counts = [mfs] * n_features if isinstance(mfs, int | np.integer) else list(mfs)
        if len(counts) != n_features:
            raise ValueError(
                f"`mfs_per_input` must have one entry per input ({n_features}), got {len(counts)}"
            )
        for count in counts:
            if not isinstance(count, numbers.Integral) or isinstance(count, bool):
                raise ValueError(f"`mfs_per_input` must hold integers, got {count!r}")
            if count < 2:
                raise ValueError(f"`mfs_per_input` must be >= 2, got {count}")
        n_rules = int(np.prod(counts))
        if n_rules > 100_000:
            raise ValueError(f"`mfs_per_input` gives {n_rules} rules, must be <= 100000")
        return [int(c) for c in counts]

    # -- learning -----------------------------------------------------------------------------
    def fit(
        self,
        X: ArrayLike,
        y: ArrayLike,
        *,
        X_check: ArrayLike | None = None,
        y_check: ArrayLike | None = None,
        callback: training.Callback | None = None,
        block_rows: int | None = None,
    ) -> ANFIS:
        """Learn from training pairs; keep the parameters at the least checking error.

        Parameters
        ----------
        X : (n, d) array of inputs.
        y : (n,) or (n, k) array of targets; k outputs give k independent systems.
        X_check, y_check : optional checking data of the same widths (both or neither).
        callback : ``callback(epoch, history)`` after every epoch; returning False stops.
        block_rows : rows per block of every pass over the data (default: as many as keep a
            block's arrays under ``cdpr.anfis.training.BLOCK_BYTES``, 64 MiB). Memory is
            bounded by the block and by the normal equations, (rules (inputs + 1))² per
            output, whatever the number of rows; the result does not depend on it (up to
            rounding).

        Returns
        -------
        self
        """
        X_arr, Y_arr, single = _as_training_data(X, y, "X", "y")
        n_mfs = self._validate(X_arr.shape[1])
        if (X_check is None) != (y_check is None):
            raise ValueError("`X_check` and `y_check` must be given together")
        Xc = Yc = None
        if X_check is not None and y_check is not None:
            Xc, Yc, _ = _as_training_data(X_check, y_check, "X_check", "y_check")
            if Xc.shape[1] != X_arr.shape[1] or Yc.shape[1] != Y_arr.shape[1]:
                raise ValueError(
                    f"checking data must have {X_arr.shape[1]} inputs and {Y_arr.shape[1]} "
                    f"outputs, got {Xc.shape[1]} and {Yc.shape[1]}"
                )
        low, high = X_arr.min(axis=0), X_arr.max(axis=0)
        for j in np.nonzero(high <= low)[0]:
            raise ValueError(
                f"input {j} of `X` is constant ({float(low[j])!r}); it cannot be partitioned"
            )
        if X_arr.shape[0] < 2:
            raise ValueError(f"`X` must have at least 2 rows, got {X_arr.shape[0]}")
        if block_rows is not None and (
            isinstance(block_rows, bool)
            or not isinstance(block_rows, numbers.Integral)
            or block_rows < 1
        ):
            raise ValueError(f"`block_rows` must be a positive integer, got {block_rows!r}")
        family = get_family(self.mf_type)
        problem = training.Problem(
            family=family,
            rules=engine.grid_rules(n_mfs),
            n_mfs=n_mfs,
            X=X_arr,
            Y=Y_arr.T.copy(),
            X_check=Xc,
            Y_check=None if Yc is None else Yc.T.copy(),
            spans=high - low,
            lse=LeastSquares(X_arr, float(self.lse_regularization)),
            block_rows=int(block_rows or 0),
        )
        settings = training.Settings(
            method=self.method,
            epochs=int(self.epochs),
            error_goal=float(self.error_goal),
            initial_step_size=float(self.initial_step_size),
            step_size_decrease_rate=float(self.step_size_decrease_rate),
            step_size_increase_rate=float(self.step_size_increase_rate),
        )
        premise = training.initial_premise(
            family, X_arr, n_mfs, Y_arr.shape[1], init=self.init, seed=self.seed
        )
        premise, consequents, history = training.train(problem, settings, premise, callback)
        self._adopt(
            RuleBase(
                premise=premise,
                consequents=consequents,
                rules=problem.rules,
                input_range=np.column_stack([low, high]),
                output_range=np.column_stack([Y_arr.min(axis=0), Y_arr.max(axis=0)]),
                single_output=single,
                mf_type=self.mf_type,
            )
        )
        self.history_ = history
        self.target_ = None
        self.input_columns_ = None
        return self

    def _adopt(self, rule_base: RuleBase) -> None:
        """Take ``rule_base`` as the learned parameters."""
        self.premise_ = rule_base.premise
        self.consequents_ = rule_base.consequents
        self.rules_ = rule_base.rules
        self.input_range_ = rule_base.input_range
        self.output_range_ = rule_base.output_range
        self.n_features_in_ = rule_base.n_inputs
        self.n_outputs_ = rule_base.n_outputs
        self._single_output = rule_base.single_output
        self._family = rule_base.family
        self.mf_type = rule_base.mf_type

    def rule_base(self) -> RuleBase:
        """The learned parameters as one value (what a ``.fis`` export writes)."""
        self._check_fitted()
        return RuleBase(
            premise=self.premise_,
            consequents=self.consequents_,
            rules=self.rules_,
            input_range=self.input_range_,
            output_range=self.output_range_,
            single_output=self._single_output,
            mf_type=self.mf_type,
        )

    @classmethod
    def from_rule_base(cls, rule_base: RuleBase, **hyper_parameters: Any) -> ANFIS:
        """A fitted model of ``rule_base`` (checked), with these hyper-parameters (default:
        one membership function count per input, as the rule base has, and its family)."""
        rule_base.check()
        hyper_parameters.setdefault("mfs_per_input", [p.shape[1] for p in rule_base.premise])
        hyper_parameters.setdefault("mf_type", rule_base.mf_type)
        model = cls(**hyper_parameters)
        model._adopt(rule_base)
        return model

    # -- inference ----------------------------------------------------------------------------
    def _check_fitted(self) -> None:
        if not hasattr(self, "consequents_"):
            raise RuntimeError("this ANFIS is not fitted yet: call `fit` or load a model first")

    def predict(self, X: ArrayLike) -> FloatArray:
        """Outputs for inputs X: the rule base's (:meth:`predict_rules`), or with a
        :attr:`target_` the sag they imply.

        Parameters
        ----------
        X : (n, d) or (d,) array.

        Returns
        -------
        (n,) array if the model was fitted on a 1-D ``y``, else (n, k).
        """
        out = self.predict_rules(X)
        if self.target_ is None:
            return out
        X_arr = np.asarray(X, dtype=float).reshape(-1, self.n_features_in_)
        sag = self.target_.sag(X_arr, out.reshape(X_arr.shape[0], -1))
        return sag[:, 0] if self._single_output else sag

    def in_domain(self, X: ArrayLike) -> NDArray[np.bool_]:
        """(n,) True where a pose lies inside the box of the training inputs
        (:attr:`input_range_`, widened by 1e-9 of each span for rounding)."""
        self._check_fitted()
        X_arr = np.asarray(X, dtype=float).reshape(-1, self.n_features_in_)
        low, high = self.input_range_[:, 0], self.input_range_[:, 1]
        slack = 1e-9 * (high - low)
        with np.errstate(invalid="ignore"):
            return np.all((X_arr >= low - slack) & (X_arr <= high + slack), axis=1)

    def predict_rules(self, X: ArrayLike) -> FloatArray:
        """The rule base's outputs for inputs X (what a ``.fis`` export computes).

        Parameters
        ----------
        X : (n, d) or (d,) array.

        Returns
        -------
        (n,) array if the model was fitted on a 1-D ``y``, else (n, k).
        """
        self._check_fitted()
        X_arr = np.asarray(X, dtype=float)
        if X_arr.ndim == 1 and X_arr.shape[0] == self.n_features_in_:
            X_arr = X_arr[None, :]
        if X_arr.ndim != 2 or X_arr.shape[1] != self.n_features_in_:
            raise ValueError(f"`X` must have shape (n, {self.n_features_in_}), got {np.shape(X)}")
        # One reduction checks finiteness (NaN fails the comparison) and finds absurd inputs,
        # which go to the general kernel and its log-domain guards.
        peak = np.abs(X_arr).max() if X_arr.size else 0.0
        if not peak < np.inf:
            raise ValueError("`X` must be finite")
        if peak > predictor.MAX_INPUT:
            out = engine.evaluate(
                self._family, self.premise_, self.rules_, self.consequents_, X_arr
            )
        else:
            out = self._predictor()(X_arr)
        return out[0] if self._single_output else out.T

    def _predictor(self) -> predictor.Predictor:
        """The prepared inference of the current parameters (rebuilt if any was replaced)."""
        cached = getattr(self, "_prepared", None)
        key = (self.consequents_, self.rules_, self.input_range_, *self.premise_)
        if (
            cached is None
            or len(cached[0]) != len(key)
            or any(a is not b for a, b in zip(cached[0], key, strict=True))
        ):
            centres = np.asarray(self.input_range_, dtype=float).mean(axis=1)
            cached = (
                key,
                predictor.Predictor(
                    self._family, self.premise_, self.rules_, self.consequents_, centres
                ),
            )
            self._prepared = cached
        return cached[1]

    @property
    def n_rules_(self) -> int:
        """Number of rules R."""
        self._check_fitted()
        return int(self.rules_.shape[0])

    # -- serialisation --------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Hyper-parameters and learned parameters as JSON-safe lists (exact float round trip)."""
        self._check_fitted()
        history = getattr(self, "history_", None)
        return {
            "format": FORMAT,
            "hyper_parameters": self._json_params(),
            "mf_type": self.mf_type,
            "single_output": self._single_output,
            "input_range": self.input_range_.tolist(),
            "output_range": self.output_range_.tolist(),
            "rules": self.rules_.tolist(),
            "premise": [p.tolist() for p in self.premise_],
            "consequents": self.consequents_.tolist(),
            "history": None if history is None else history.to_dict(),
            **({} if self.target_ is None else {"target": self.target_.to_dict()}),
            **({} if self.input_columns_ is None else {"input_columns": list(self.input_columns_)}),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ANFIS:
        """Rebuild a fitted model from :meth:`to_dict` output."""
        if data.get("format") != FORMAT:
            raise ValueError(f"`format` must be {FORMAT!r}, got {data.get('format')!r}")
        model = cls(**data["hyper_parameters"])
        premise = [np.array(p, dtype=float) for p in data["premise"]]
        rule_base = RuleBase(
            premise=premise,
            consequents=np.array(data["consequents"], dtype=float),
            rules=np.array(data["rules"], dtype=np.int64).reshape(-1, len(premise)),
            input_range=np.array(data["input_range"], dtype=float).reshape(len(premise), 2),
            output_range=np.array(data["output_range"], dtype=float).reshape(-1, 2),
            single_output=bool(data["single_output"]),
            mf_type=get_family(data["mf_type"]).name,
        )
        rule_base.check()
        model._adopt(rule_base)
        if data.get("history") is not None:
            model.history_ = training.TrainingHistory.from_dict(data["history"])
        if data.get("target") is not None:
            target = HorizontalForce.from_dict(data["target"])
            if target.n_cables != model.n_outputs_:
                raise ValueError(
                    f"`target` has {target.n_cables} cables, the model {model.n_outputs_} outputs"
                )
            if model.n_features_in_ != 3:
                raise ValueError("a model with a `target` must have 3 inputs (x, y, z)")
            model.target_ = target
        if data.get("input_columns") is not None:
            columns = tuple(int(c) for c in data["input_columns"])
            if len(columns) != model.n_features_in_ or not set(columns) <= set(range(6)):
                raise ValueError(
                    f"`input_columns` must name one pose column (0-5) per input "
                    f"({model.n_features_in_}), got {list(columns)}"
                )
            model.input_columns_ = columns
        return model

    def to_fis(
        self,
        name: str = "anfis",
        *,
        input_names: Sequence[str] | None = None,
        output_names: Sequence[str] | None = None,
    ) -> list[str]:
        """MATLAB ``.fis`` texts, one per output (see :mod:`cdpr.anfis.fis`); the variable
        names as in :func:`cdpr.anfis.fis_text.write_texts`. A model with a :attr:`target_`
        exports its rule base (ln H per cable) and states the target's statics; one with
        :attr:`input_columns_` names its inputs after the pose (x, y, z, roll, pitch, yaw)."""
        if input_names is None and self.input_columns_ is not None:
            input_names = [POSE_INPUTS[column] for column in self.input_columns_]
        return fis_text.write_texts(
            self.rule_base(),
            name=name,
            input_names=input_names,
            output_names=output_names,
            statics=None if self.target_ is None else self.target_.statics,
        )

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"ANFIS({args})"


def _as_training_data(
    X: ArrayLike, y: ArrayLike, x_name: str, y_name: str
) -> tuple[FloatArray, FloatArray, bool]:
    X_arr = np.asarray(X, dtype=float)
    Y_arr = np.asarray(y, dtype=float)
    if X_arr.ndim != 2:
        raise ValueError(f"`{x_name}` must have shape (n, d), got {X_arr.shape}")
    single = Y_arr.ndim == 1
    if single:
        Y_arr = Y_arr[:, None]
    if Y_arr.ndim != 2 or Y_arr.shape[0] != X_arr.shape[0]:
        raise ValueError(
            f"`{y_name}` must have shape ({X_arr.shape[0]},) or ({X_arr.shape[0]}, k), "
            f"got {np.shape(y)}"
        )
    if not (np.isfinite(X_arr).all() and np.isfinite(Y_arr).all()):
        raise ValueError(f"`{x_name}` and `{y_name}` must be finite")
    return X_arr, Y_arr, single
