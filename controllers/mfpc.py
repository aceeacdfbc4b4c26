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


class MfpcTracker:
    """Per axis an ultra-local model on the tracking error, with no model knowledge:

        d(e_x)/dt = F_x + alpha_x u1,     d(e_y)/dt = F_y + alpha_y u2,     e = z - z_ref,

    F estimated by the algebraic estimator on (e, u) (F also takes -dz_ref/dt), and the
    receding-horizon optimum over a CONSTANT horizon H in closed form (mfpc_command). The
    heading u2 is kept in [-u2_limit, u2_limit], strictly inside (-pi/2, pi/2), since the model
    uses u2 itself rather than sin(u2); the estimator sees the command actually applied.
    """

    inputs = INPUTS
    outputs = OUTPUTS

    def __init__(self, alpha_x: float, alpha_y: float, horizon_s: float, weight_q: float, weight_r: float,
                 window_s: float, u2_limit_rad: float, ts: float, name: str = "controller"):
        if not 0.0 < u2_limit_rad < math.pi / 2:
            raise ValueError(f"u2 limit {u2_limit_rad} rad must be inside (0, pi/2)")
        self.name = name
        self.alpha_x, self.alpha_y, self.u2_limit = alpha_x, alpha_y, u2_limit_rad
        self.gain_x = mfpc_gain(alpha_x, horizon_s, weight_q, weight_r)
        self.gain_y = mfpc_gain(alpha_y, horizon_s, weight_q, weight_r)
        self.estimator = AlgebraicEstimator(window_s, ts, alpha=(alpha_x, alpha_y), channels=2)

    def step(self, k: int, t: float, inputs) -> dict[str, float]:
        ex = inputs["x_meas"] - inputs["x_ref"]
        ey = inputs["y_meas"] - inputs["y_ref"]
        fhat_x, fhat_y = self.estimator.estimate((ex, ey))
        u1 = mfpc_command(ex, fhat_x, self.alpha_x, self.gain_x)
        u2 = min(max(mfpc_command(ey, fhat_y, self.alpha_y, self.gain_y), -self.u2_limit), self.u2_limit)
        self.estimator.apply((u1, u2))
        return {"u1": u1, "u2": u2, "Fhat_x": fhat_x, "Fhat_y": fhat_y}
