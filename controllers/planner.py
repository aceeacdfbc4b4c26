"""The planner block: turns the reference into the active reference for the tracker."""

from __future__ import annotations

import math

INPUTS = {"x_meas": "m", "y_meas": "m"}
OUTPUTS = {
    "x_ref": "m", "y_ref": "m", "vx_ref": "m/s", "vy_ref": "m/s",
    "u1_ref": "m/s", "u2_ref": "rad", "tau": "s", "mode": "",
}


class Planner:
    """Active reference p_ref(t + tau) and its velocity, with the open-loop commands
    u1_ref = |v_ref| and u2_ref = atan2(vy_ref, vx_ref) that follow it exactly."""

    inputs = INPUTS
    outputs = OUTPUTS

    def __init__(self, reference, name: str = "planner"):
        self.name = name
        self.reference = reference
        self.tau = 0.0

    def step(self, k: int, t: float, inputs) -> dict:
        x, y, vx, vy = self.reference(t + self.tau)
        return {"x_ref": x, "y_ref": y, "vx_ref": vx, "vy_ref": vy, "u1_ref": math.hypot(vx, vy),
                "u2_ref": math.atan2(vy, vx), "tau": self.tau, "mode": "tracking"}
