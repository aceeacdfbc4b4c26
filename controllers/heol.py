"""Flatness-based tracking with the HEOL feedback (docs/algorithms.md section 2)."""

from __future__ import annotations

import math

from controllers.estimator import AlgebraicEstimator

INPUTS = {"x_meas": "m", "y_meas": "m", "x_ref": "m", "y_ref": "m", "vx_ref": "m/s", "vy_ref": "m/s"}
OUTPUTS = {"u1": "m/s", "u2": "rad", "Fhat_x": "m/s", "Fhat_y": "m/s"}


class HeolTracker:
    """The intelligent proportional controller on the flat outputs x, y.

    With nu1 = u1 cos u2 and nu2 = u1 sin u2 the car is two integrators dx/dt = nu1,
    dy/dt = nu2. On Dz = z - z_ref the homeostat is d(Dx)/dt = F_x + Dnu1 (same for y), and

        Dnu1 = -(Fhat_x + K_x Dx),      Dnu2 = -(Fhat_y + K_y Dy),
        u1 = sqrt(nu1^2 + nu2^2),       u2 = atan2(nu2, nu1),

    with Fhat_x, Fhat_y from the algebraic estimator (alpha = 1) on (Dx, Dnu1) and (Dy, Dnu2).
    (The paper's Fhat_y repeats Dx and Du1, a typo: it uses Dy and Dnu2 here.)
    """

    inputs = INPUTS
    outputs = OUTPUTS

    def __init__(self, gain_x_per_s: float, gain_y_per_s: float, window_s: float, ts: float, name: str = "controller"):
        self.name = name
        self.gain_x, self.gain_y = gain_x_per_s, gain_y_per_s
        self.estimator = AlgebraicEstimator(window_s, ts, alpha=1.0, channels=2)

    def step(self, k: int, t: float, inputs) -> dict[str, float]:
        dx = inputs["x_meas"] - inputs["x_ref"]
        dy = inputs["y_meas"] - inputs["y_ref"]
        fhat_x, fhat_y = self.estimator.estimate((dx, dy))
        dnu1 = -(fhat_x + self.gain_x * dx)
        dnu2 = -(fhat_y + self.gain_y * dy)
        self.estimator.apply((dnu1, dnu2))
        nu1 = inputs["vx_ref"] + dnu1
        nu2 = inputs["vy_ref"] + dnu2
        return {"u1": math.sqrt(nu1 * nu1 + nu2 * nu2), "u2": math.atan2(nu2, nu1), "Fhat_x": fhat_x, "Fhat_y": fhat_y}
