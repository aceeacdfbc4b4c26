"""Pure pursuit, a classical baseline: head for a point ahead on the active reference."""

from __future__ import annotations

import math

INPUTS = {"x_meas": "m", "y_meas": "m", "x_ref": "m", "y_ref": "m", "vx_ref": "m/s", "vy_ref": "m/s"}
OUTPUTS = {"u1": "m/s", "u2": "rad"}


class PurePursuit:
    """The lookahead point is where the active reference will be in T_la seconds,
    p_la = p_ref + T_la v_ref; the car heads straight for it and would reach it in T_la:

        u2 = atan2(y_la - y, x_la - x),      u1 = |p_la - p| / T_la.

    The heading is an input of this car (no steering dynamics), so the pursuit needs no
    curvature law. No mismatch estimate: the crosswind shows up as a tracking error."""

    inputs = INPUTS
    outputs = OUTPUTS

    def __init__(self, lookahead_s: float, name: str = "controller"):
        if not lookahead_s > 0.0:
            raise ValueError(f"lookahead {lookahead_s} s must be > 0")
        self.name, self.lookahead = name, lookahead_s

    def step(self, k: int, t: float, inputs) -> dict[str, float]:
        dx = inputs["x_ref"] + self.lookahead * inputs["vx_ref"] - inputs["x_meas"]
        dy = inputs["y_ref"] + self.lookahead * inputs["vy_ref"] - inputs["y_meas"]
        return {"u1": math.sqrt(dx * dx + dy * dy) / self.lookahead, "u2": math.atan2(dy, dx)}
