"""Model-free predictive control (docs/algorithms.md section 3)."""

from __future__ import annotations

import math

from controllers.estimator import AlgebraicEstimator

INPUTS = {"x_meas": "m", "y_meas": "m", "x_ref": "m", "y_ref": "m"}
OUTPUTS = {"u1": "m/s", "u2": "rad", "Fhat_x": "m/s", "Fhat_y": "m/s"}


def mfpc_gain(alpha: float, horizon_s: float, weight_q: float, weight_r: float) -> float:
    """The feedback gain lambda coth(lambda H), lambda = alpha sqrt(q / r), of the receding-horizon
    optimum of int_0^H (q e^2 + r u^2) dt with de/dt = F + alpha u and e(H) = 0."""
    lam = alpha * math.sqrt(weight_q / weight_r)
    return lam / math.tanh(lam * horizon_s)


def mfpc_command(e: float, fhat: float, alpha: float, gain: float) -> float:
    """u = -(lambda coth(lambda H) e + Fhat) / alpha.

    Euler-Lagrange on q e^2 + r ((de/dt - F) / alpha)^2 gives d2e/dt2 = lambda^2 e, so with
    e(H) = 0 the optimum is e(t) = e0 sinh(lambda (H - t)) / sinh(lambda H), whatever F; its
    slope at t = 0 is -lambda coth(lambda H) e0 = F + alpha u.
    """
    return -(gain * e + fhat) / alpha


def mfpc_speed(e: float, fhat: float, alpha: float, gain: float, floor: float) -> float:
    """The receding-horizon optimum under the constraint u >= floor over the horizon (alpha > 0):

        u1 = max(floor, -(lambda coth(lambda H) e + Fhat) / alpha).

    Why the projection of the unconstrained first input is the constrained first input: the
    unconstrained optimal input along the horizon is
    u*(t) = -(lambda e0 cosh(lambda (H - t)) / sinh(lambda H) + F) / alpha. For e0 > 0 (ahead of
    the reference) it increases with t, so if u*(0) < floor the constrained optimum rides the
    bound from t = 0 on (u(0) = floor) and joins an unconstrained arc later; if u*(0) >= floor
    the whole u*(t) is feasible and optimal. For e0 <= 0 it decreases with t, from
    u*(0) >= -F / alpha, and ends at u*(H) = -(lambda e0 / sinh(lambda H) + F) / alpha, which is
    above the floor whenever F <= -alpha floor: the reference moving forward (F carries
    -dx_ref/dt), which is MFPC's x axis. Where the terminal condition e(H) = 0 cannot be met
    with u >= floor (far ahead), the best first input is the floor as well.
    """
    return max(floor, mfpc_command(e, fhat, alpha, gain))


class MfpcTracker:
    """Per axis an ultra-local model on the tracking error, with no model knowledge:

        d(e_x)/dt = F_x + alpha_x u1,     d(e_y)/dt = F_y + alpha_y u2,     e = z - z_ref,

    F estimated by the algebraic estimator on (e, u) (F also takes -dz_ref/dt), and the
    receding-horizon optimum over a CONSTANT horizon H in closed form (mfpc_command), with two
    constraints:

    - the heading u2 in [-u2_limit, u2_limit], strictly inside (-pi/2, pi/2), since the model
      uses u2 itself rather than sin(u2);
    - the speed u1 >= u1_min (mfpc_speed): the car never reverses. With u1 < 0 the sign of
      dy/dt = u1 (1 + p) sin u2 flips against alpha_y > 0 and the y axis turns unstable. The
      floor u1_min > 0 keeps the heading effective while the car waits for its reference
      (at u1 = 0 the heading moves nothing).

    The estimator sees the commands actually applied. Until its window is full, Fhat is the
    one part of F the tracker knows exactly, the reference's own motion: Fhat = -dz_ref/dt from
    the last two reference samples (instead of 0, which would leave the car standing, then
    rushing, at the start).
    """

    inputs = INPUTS
    outputs = OUTPUTS

    def __init__(self, alpha_x: float, alpha_y: float, horizon_s: float, weight_q: float, weight_r: float,
                 window_s: float, u2_limit_rad: float, ts: float, u1_min_m_per_s: float = 0.0,
                 name: str = "controller"):
        if not 0.0 < u2_limit_rad < math.pi / 2:
            raise ValueError(f"u2 limit {u2_limit_rad} rad must be inside (0, pi/2)")
        self.name = name
        self.alpha_x, self.alpha_y, self.u2_limit, self.u1_min = alpha_x, alpha_y, u2_limit_rad, u1_min_m_per_s
        self.ts = ts
        self.gain_x = mfpc_gain(alpha_x, horizon_s, weight_q, weight_r)
        self.gain_y = mfpc_gain(alpha_y, horizon_s, weight_q, weight_r)
        self.estimator = AlgebraicEstimator(window_s, ts, alpha=(alpha_x, alpha_y), channels=2)
        self._reference = None  # the previous (x_ref, y_ref), while the window fills

    def step(self, k: int, t: float, inputs) -> dict[str, float]:
        x_ref, y_ref = inputs["x_ref"], inputs["y_ref"]
        ex = inputs["x_meas"] - x_ref
        ey = inputs["y_meas"] - y_ref
        fhat_x, fhat_y = self.estimator.estimate((ex, ey))
        if not self.estimator.full:
            previous = self._reference or (x_ref, y_ref)
            fhat_x, fhat_y = -(x_ref - previous[0]) / self.ts, -(y_ref - previous[1]) / self.ts
            self._reference = (x_ref, y_ref)
        u1 = mfpc_speed(ex, fhat_x, self.alpha_x, self.gain_x, self.u1_min)
        u2 = min(max(mfpc_command(ey, fhat_y, self.alpha_y, self.gain_y), -self.u2_limit), self.u2_limit)
        self.estimator.apply((u1, u2))
        return {"u1": u1, "u2": u2, "Fhat_x": fhat_x, "Fhat_y": fhat_y}
