"""Model-free predictive control (docs/algorithms.md section 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.mfpc import MfpcTracker, mfpc_command, mfpc_gain


def brute_force_first_input(e0, f, alpha, horizon, q, r, n=4000):
    """Minimise sum (q e_i^2 + r u_i^2) dt with e_{i+1} = e_i + dt (f + alpha u_i), e_n = 0,
    over u_0..u_{n-1}, as an equality-constrained least-squares problem (KKT system)."""
    dt = horizon / n
    # e_i = e0 + dt * (i f + alpha * sum_{j<i} u_j): e = c + M u
    lower = np.tril(np.ones((n, n)), -1)
    c = e0 + dt * f * np.arange(n)
    m = dt * alpha * lower
    # cost dt (q |c + M u|^2 + r |u|^2), constraint e_n = e0 + dt (n f + alpha sum u) = 0
    h = 2 * dt * (q * m.T @ m + r * np.eye(n))
    g = 2 * dt * q * m.T @ c
    a = np.full((1, n), dt * alpha)
    b = np.array([-(e0 + dt * n * f)])
    kkt = np.block([[h, a.T], [a, np.zeros((1, 1))]])
    solution = np.linalg.solve(kkt, np.concatenate([-g, b]))
    return solution[0]


@pytest.mark.parametrize("e0, f, alpha, horizon, q, r", [
    (0.8, 0.3, 1.0, 1.0, 1.0, 1.0),
    (-0.5, -1.2, 2.0, 0.5, 9.0, 1.0),
    (1.5, 0.0, 0.7, 2.0, 1.0, 4.0),
])
def test_closed_form_matches_the_numerical_optimum(e0, f, alpha, horizon, q, r):
    closed = mfpc_command(e0, f, alpha, mfpc_gain(alpha, horizon, q, r))
    assert closed == pytest.approx(brute_force_first_input(e0, f, alpha, horizon, q, r), rel=2e-3, abs=2e-3)


def test_gain_is_lambda_coth_lambda_h():
    lam = 2.0 * math.sqrt(9.0 / 1.0)
    assert mfpc_gain(2.0, 0.5, 9.0, 1.0) == pytest.approx(lam * math.cosh(lam * 0.5) / math.sinh(lam * 0.5))


def test_u2_stays_strictly_inside_its_bound_and_the_estimator_sees_the_applied_input():
    ts, limit, f = 0.01, 1.2, 0.4
    tracker = MfpcTracker(1.0, 1.0, 1.0, 9.0, 1.0, 0.3, limit, ts)
    y = 5.0  # far off: the command saturates
    for k in range(200):
        out = tracker.step(k, k * ts, {"x_meas": 0.0, "y_meas": y, "x_ref": 0.0, "y_ref": 0.0})
        assert abs(out["u2"]) <= limit
        y += ts * (f + 1.0 * out["u2"])  # the ultra-local model with the applied input
    assert out["Fhat_y"] == pytest.approx(f, abs=1e-9)


def test_u2_limit_must_be_inside_half_pi():
    with pytest.raises(ValueError, match="inside"):
        MfpcTracker(1.0, 1.0, 1.0, 1.0, 1.0, 0.5, math.pi / 2, 0.01)
