"""The algebraic estimator (docs/algorithms.md section 4) and the HEOL tracker (section 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.estimator import AlgebraicEstimator, estimator_weights
from controllers.heol import HeolTracker


@pytest.mark.parametrize("alpha", [1.0, 2.5, -0.7])
def test_exact_on_zero_order_hold_data_with_arbitrary_inputs(alpha):
    ts, rng = 0.01, np.random.default_rng(3)
    estimator = AlgebraicEstimator(0.5, ts, alpha=alpha, channels=2)
    y, f = np.array([3.0, -1.0]), np.array([0.7, -2.2])
    for k in range(300):
        fhat = estimator.estimate(y)
        if k >= estimator.n:
            assert np.allclose(fhat, f, rtol=0, atol=1e-9)
        else:
            assert fhat == [0.0, 0.0]  # held at 0 until the window is full
        u = rng.normal(scale=5.0, size=2)
        estimator.apply(u)
        y = y + ts * (f + alpha * u)


def test_weights_match_the_paper_integral_and_sum_as_documented():
    n, ts = 50, 0.01
    w_y, w_u = estimator_weights(n, ts, alpha=1.0)
    assert math.isclose(-w_u.sum(), 1.0, rel_tol=1e-12)  # input weights sum to one
    assert abs(w_y.sum()) < 1e-9  # the slope ignores a constant
    # the slope weights applied to y = t give 1 (a least-squares slope)
    assert math.isclose(w_y @ (np.arange(n + 1) * ts), 1.0, rel_tol=1e-12)
    # the continuous kernel -(6/T^3)(T - 2 sigma) ds, sigma = 0 the OLDEST sample, up to the
    # discretisation factor (N+1)(N+2)/N^2 (6 % at N = 50): same sign and shape
    T = n * ts
    sigma = np.arange(n + 1) * ts
    kernel = -(6 / T**3) * (T - 2 * sigma) * ts
    assert np.allclose(w_y * (n + 1) * (n + 2) / n**2, kernel, rtol=1e-9, atol=1e-12)


def test_noise_gain_as_stated():
    n, ts = 50, 0.01
    w_y, _ = estimator_weights(n, ts, alpha=1.0)
    assert math.isclose(np.linalg.norm(w_y), math.sqrt(12 * ts / (n * ts) ** 3), rel_tol=0.05)


def test_window_must_span_two_steps():
    with pytest.raises(ValueError, match="at least 2 steps"):
        AlgebraicEstimator(0.01, 0.01)


def test_heol_uses_y_in_the_y_estimate():
    """The paper's Fhat_y repeats Dx and Du1; here a y error alone moves only u on the y axis."""
    tracker = HeolTracker(1.0, 1.0, 0.1, 0.01)
    inputs = {"x_meas": 0.0, "y_meas": 0.0, "x_ref": 0.0, "y_ref": 0.0, "vx_ref": 1.0, "vy_ref": 0.0}
    for k in range(30):
        out = tracker.step(k, k * 0.01, {**inputs, "y_meas": 0.2 * k * 0.01})  # y drifts away
    assert out["Fhat_x"] == pytest.approx(0.0, abs=1e-12)
    assert abs(out["Fhat_y"]) > 0.05  # with the typo, Fhat_y would see Dx = 0 and stay 0
    assert out["u2"] < 0  # steers back towards y_ref


def test_heol_commands_follow_the_reference_exactly_on_it():
    tracker = HeolTracker(2.0, 2.0, 0.5, 0.01)
    out = tracker.step(0, 0.0, {"x_meas": 1.0, "y_meas": 2.0, "x_ref": 1.0, "y_ref": 2.0, "vx_ref": 0.6, "vy_ref": 0.8})
    assert out["u1"] == pytest.approx(1.0) and out["u2"] == pytest.approx(math.atan2(0.8, 0.6))
