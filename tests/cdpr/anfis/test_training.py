"""Learning: Jang's step-size rule, monotone error under least squares with small steps,
checking-data model selection, callbacks, k outputs trained together and independently."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr.anfis import ANFIS
from cdpr.anfis.datasets import sinc_surface, three_input
from cdpr.anfis.training import next_step_size


def _rule(errors: list[float], step: float = 1.0) -> float:
    return float(next_step_size(np.array(errors)[:, None], np.array([step]), 1.1, 0.9)[0])


def test_step_size_up_after_four_consecutive_reductions() -> None:
    assert _rule([5.0, 4.0, 3.0, 2.0, 1.0]) == pytest.approx(1.1, rel=1e-15)
    assert _rule([9.0, 5.0, 4.0, 3.0, 2.0, 1.0]) == pytest.approx(1.1, rel=1e-15)
    assert _rule([4.0, 3.0, 2.0, 1.0]) == 1.0  # only three reductions yet


def test_step_size_down_after_two_increase_reduction_pairs() -> None:
    assert _rule([1.0, 2.0, 1.5, 2.5, 2.0]) == pytest.approx(0.9, rel=1e-15)
    assert _rule([2.0, 1.0, 2.0, 1.0, 2.0]) == 1.0  # reduction first: not the pattern
    assert _rule([1.0, 2.0, 1.5, 1.4, 1.3]) == 1.0  # mixed: unchanged
    assert _rule([1.0, 1.0, 1.0, 1.0, 1.0]) == 1.0  # flat: unchanged


def test_step_size_history_follows_the_rule_during_training() -> None:
    X, y = sinc_surface()
    model = ANFIS(mfs_per_input=4, epochs=60, initial_step_size=0.1).fit(X, y)
    errors = model.history_.train_rmse[:, 0]
    steps = model.history_.step_size[:, 0]
    expected = 0.1
    for epoch in range(errors.size):
        expected = _rule(list(errors[: epoch + 1]), expected)
        assert steps[epoch] == pytest.approx(expected, rel=1e-12)
    assert steps.max() > 0.1  # it did grow somewhere


def test_training_error_decreases_monotonically_with_small_steps() -> None:
    X, y = sinc_surface()
    model = ANFIS(
        mfs_per_input=4, epochs=40, initial_step_size=1e-3, step_size_increase_rate=1.0
    ).fit(X, y)
    errors = model.history_.train_rmse[:, 0]
    assert np.all(np.diff(errors) <= 1e-12 * errors[0])
    assert errors[-1] < errors[0]


@pytest.mark.parametrize("method", ["hybrid", "lm", "backprop"])
def test_every_method_learns(method: str) -> None:
    X, y, Xc, _yc = three_input()
    model = ANFIS(mfs_per_input=2, method=method, epochs=30).fit(X, y)
    errors = model.history_.train_rmse[:, 0]
    assert errors.min() < 0.9 * errors[0]
    assert np.isfinite(model.predict(Xc)).all()


def test_lm_error_never_increases() -> None:
    X, y = sinc_surface()
    model = ANFIS(mfs_per_input=4, method="lm", epochs=30).fit(X, y)
    assert np.all(np.diff(model.history_.train_rmse[:, 0]) <= 1e-15)


def test_checking_data_keep_the_parameters_at_the_least_checking_error() -> None:
    X, y, Xc, yc = three_input()
    model = ANFIS(mfs_per_input=2, epochs=40, initial_step_size=0.5).fit(
        X, y, X_check=Xc, y_check=yc
    )
    check = model.history_.check_rmse
    assert check is not None and check.shape == (40, 1)
    best = int(np.argmin(check[:, 0]))
    assert model.history_.best_epoch.tolist() == [best]
    final = np.sqrt(np.mean((model.predict(Xc) - yc) ** 2))
    assert final == pytest.approx(check[best, 0], rel=1e-10)


def test_without_checking_data_the_least_training_error_is_kept() -> None:
    X, y = sinc_surface()
    model = ANFIS(mfs_per_input=3, epochs=25, initial_step_size=0.5).fit(X, y)
    train = model.history_.train_rmse[:, 0]
    assert model.history_.check_rmse is None
    final = np.sqrt(np.mean((model.predict(X) - y) ** 2))
    assert final == pytest.approx(train.min(), rel=1e-10)


def test_k_outputs_train_together_exactly_as_separately() -> None:
    X, y, Xc, yc = three_input()
    Y = np.column_stack([y, np.sqrt(y), -2.0 * y + 1.0])
    Yc = np.column_stack([yc, np.sqrt(yc), -2.0 * yc + 1.0])
    settings = dict(mfs_per_input=2, epochs=15, initial_step_size=0.2)
    together = ANFIS(**settings).fit(X, Y, X_check=Xc, y_check=Yc)
    assert together.predict(Xc).shape == (125, 3)
    for k in range(3):
        alone = ANFIS(**settings).fit(X, Y[:, k], X_check=Xc, y_check=Yc[:, k])
        np.testing.assert_allclose(
            together.history_.train_rmse[:, k], alone.history_.train_rmse[:, 0], rtol=1e-9, atol=0
        )
        np.testing.assert_allclose(
            together.predict(Xc)[:, k], alone.predict(Xc), rtol=1e-9, atol=1e-12
        )


def test_callback_sees_each_epoch_and_can_stop() -> None:
    X, y = sinc_surface()
    seen: list[int] = []

    def callback(epoch: int, history) -> bool:
        seen.append(epoch)
        assert history.n_epochs == epoch + 1
        return epoch < 4

    model = ANFIS(mfs_per_input=3, epochs=50).fit(X, y, callback=callback)
    assert seen == [0, 1, 2, 3, 4]
    assert model.history_.n_epochs == 5


def test_error_goal_stops_training() -> None:
    X, y = sinc_surface()
    first = ANFIS(mfs_per_input=4, epochs=1).fit(X, y).history_.train_rmse[0, 0]
    model = ANFIS(mfs_per_input=4, epochs=100, error_goal=first * 1.01).fit(X, y)
    assert model.history_.n_epochs == 1


def test_fcm_initialisation_is_seeded_and_learns() -> None:
    X, y, Xc, _yc = three_input()
    a = ANFIS(mfs_per_input=2, init="fcm", seed=3, epochs=10, initial_step_size=0.1).fit(X, y)
    b = ANFIS(mfs_per_input=2, init="fcm", seed=3, epochs=10, initial_step_size=0.1).fit(X, y)
    np.testing.assert_array_equal(a.predict(Xc), b.predict(Xc))
    errors = a.history_.train_rmse[:, 0]
    assert errors[-1] < 0.5 * errors[0]


def test_mixed_membership_counts_per_input() -> None:
    X, y, _, _ = three_input()
    model = ANFIS(mfs_per_input=[2, 3, 2], mf_type="gauss2", epochs=5).fit(X, y)
    assert model.n_rules_ == 12
    assert [p.shape[1] for p in model.premise_] == [2, 3, 2]


def test_rounding_level_changes_do_not_move_the_step_size() -> None:
    # Differences of 1e-14 relative are noise, not reductions or increases.
    noisy = [1.0, 1.0 - 1e-14, 1.0 - 2e-14, 1.0 - 3e-14, 1.0 - 4e-14]
    assert _rule(noisy) == 1.0
    assert _rule([1.0, 1.0 + 1e-14, 1.0, 1.0 + 1e-14, 1.0]) == 1.0
