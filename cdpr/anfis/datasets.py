"""The data sets of Jang's 1993 ANFIS paper (IEEE Trans. SMC 23(3)), for tests and benchmarks.

- Example 1: z = sinc(x) sinc(y) on the 121-point grid {-10, -8, ..., 10}^2.
- Example 2: o = (1 + x^0.5 + y^-1 + z^-1.5)^2, 216 training points on {1..6}^3 and 125
  checking points on {1.5..5.5}^3.
- Example 4: the Mackey–Glass series (tau = 17, x(0) = 1.2, x(t) = 0 for t < 0) by fourth-order
  Runge–Kutta with step 0.1; inputs x(t-18), x(t-12), x(t-6), x(t), output x(t+6) for
  t = 118..1117, the first 500 pairs for training and the last 500 for checking.
"""

from __future__ import annotations

import numpy as np

from cdpr.types import FloatArray


def _grid(values: FloatArray, dims: int) -> FloatArray:
    mesh = np.meshgrid(*([values] * dims), indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def sinc_surface() -> tuple[FloatArray, FloatArray]:
    """Example 1: X (121, 2), y (121,) with sinc(u) = sin(u) / u (1 at 0)."""
    X = _grid(np.arange(-10.0, 11.0, 2.0), 2)
    y = np.sinc(X[:, 0] / np.pi) * np.sinc(X[:, 1] / np.pi)
    return X, y


def three_input_function(X: FloatArray) -> FloatArray:
    """Example 2's target (1 + x^0.5 + y^-1 + z^-1.5)^2 for X (n, 3) > 0."""
    return np.asarray((1.0 + X[:, 0] ** 0.5 + 1.0 / X[:, 1] + X[:, 2] ** -1.5) ** 2)


def three_input() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Example 2: X_train (216, 3), y_train, X_check (125, 3), y_check."""
    X = _grid(np.arange(1.0, 7.0), 3)
    X_check = _grid(np.arange(1.5, 6.0), 3)
    return X, three_input_function(X), X_check, three_input_function(X_check)


def mackey_glass_series(
    t_end: float = 1200.0, tau: float = 17.0, x0: float = 1.2, dt: float = 0.1
) -> FloatArray:
    """x(t) at t = 0, 1, ..., t_end of dx/dt = 0.2 x(t - tau) / (1 + x(t - tau)^10) - 0.1 x(t).

    RK4 with step ``dt`` (tau a multiple of it); the delayed value at a half step is the mean of
    its two grid neighbours.
    """
    lag = round(tau / dt)
    steps = round(t_end / dt)
    x = np.zeros(steps + 1)
    x[0] = x0

    def rate(now: float, delayed: float) -> float:
        return 0.2 * delayed / (1.0 + delayed**10) - 0.1 * now

    for i in range(steps):
        # The history is 0 before t = 0 and jumps to x0 there; a step ending at t = tau still
        # sees the left limit 0, so no stage straddles the jump.
        if i >= lag:
            delayed, delayed_next = x[i - lag], x[i + 1 - lag]
        else:
            delayed = delayed_next = 0.0
        delayed_mid = 0.5 * (delayed + delayed_next)
        k1 = rate(x[i], delayed)
        k2 = rate(x[i] + 0.5 * dt * k1, delayed_mid)
        k3 = rate(x[i] + 0.5 * dt * k2, delayed_mid)
        k4 = rate(x[i] + dt * k3, delayed_next)
        x[i + 1] = x[i] + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    per_unit = round(1.0 / dt)
    return x[::per_unit]


def mackey_glass() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Example 4: X_train (500, 4), y_train (500,), X_check (500, 4), y_check (500,)."""
    series = mackey_glass_series()
    t = np.arange(118, 1118)
    data = np.column_stack(
        [series[t - 18], series[t - 12], series[t - 6], series[t], series[t + 6]]
    )
    return data[:500, :4], data[:500, 4], data[500:, :4], data[500:, 4]
