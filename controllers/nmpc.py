"""Nonlinear MPC with CasADi and IPOPT, a classical baseline that takes the detected obstacles
as constraints."""

from __future__ import annotations

import json
import math

import numpy as np

from controllers.geometry import obstacle_from_dict

INPUTS = {"x_meas": "m", "y_meas": "m", "x_ref": "m", "y_ref": "m", "vx_ref": "m/s", "vy_ref": "m/s",
          "detected": ""}
OUTPUTS = {"u1": "m/s", "u2": "rad", "solve_ms": "ms"}
MAX_OBSTACLES = 4
FAR = 1e6  # where unused obstacle slots sit


class Nmpc:
    """Over N stages of dt, with the nominal model (no mismatch) x+ = x + dt u1 cos u2,
    y+ = y + dt u1 sin u2, minimise

        sum_i |p_i - p_ref(t + i dt)|^2 + w_speed (u1_i - |v_ref|)^2 + w_turn (u2_i - u2_{i-1})^2

    with the active reference extrapolated at constant velocity, 0 <= u1 <= u1_max, and every
    detected obstacle as the constraint |p_i - c|^2 >= (R + margin)^2 on the circle that holds
    its danger zone. Solved every `solve_every` steps, warm-started from the previous plan; the
    first input is applied until the next solve."""

    inputs = INPUTS
    outputs = OUTPUTS

    def __init__(self, horizon_steps: int, stage_s: float, weight_speed: float, weight_turn: float,
                 u1_max: float, margin_m: float, solve_every: int, name: str = "controller"):
        import casadi

        self.name = name
        self.margin, self.solve_every = margin_m, solve_every
        self.n, self.dt = horizon_steps, stage_s
        opti = casadi.Opti()
        u = opti.variable(2, self.n)
        start = opti.parameter(2)
        reference = opti.parameter(2, self.n)
        speed = opti.parameter()
        previous_heading = opti.parameter()
        obstacles = opti.parameter(3, MAX_OBSTACLES)  # centre x, centre y, radius
        cost, p, heading = 0, start, previous_heading
        for i in range(self.n):
            p = p + self.dt * casadi.vertcat(u[0, i] * casadi.cos(u[1, i]), u[0, i] * casadi.sin(u[1, i]))
            cost += casadi.sumsqr(p - reference[:, i]) + weight_speed * (u[0, i] - speed) ** 2 \
                + weight_turn * (u[1, i] - heading) ** 2
            heading = u[1, i]
            for j in range(MAX_OBSTACLES):
                opti.subject_to(casadi.sumsqr(p - obstacles[:2, j]) >= obstacles[2, j] ** 2)
        opti.minimize(cost)
        opti.subject_to(opti.bounded(0.0, u[0, :], u1_max))
        opti.solver("ipopt", {"print_time": False, "error_on_fail": False, "ipopt.print_level": 0,
                              "ipopt.sb": "yes", "ipopt.max_iter": 200, "ipopt.tol": 1e-6})
        # the decision variable as an input of the function is the initial guess (warm start)
        self._solve = opti.to_function("nmpc", [start, reference, speed, previous_heading, obstacles, u], [u])
        self._plan = None
        self._obstacles = np.tile(np.array([[FAR], [FAR], [0.0]]), (1, MAX_OBSTACLES))
        self._detected = "[]"
        self._command = (0.0, 0.0)

    def _learn(self, detected: str) -> None:
        for j, item in enumerate(json.loads(detected)[:MAX_OBSTACLES]):
            zone = obstacle_from_dict(item).zone_polygon(self.margin)
            cx, cy = np.mean(zone, axis=0)
            self._obstacles[:, j] = (cx, cy, max(math.hypot(x - cx, y - cy) for x, y in zone))

    def step(self, k: int, t: float, inputs) -> dict[str, float]:
        import time

        if inputs["detected"] != self._detected:
            self._detected = inputs["detected"]
            self._learn(self._detected)
        solve_ms = 0.0
        if k % self.solve_every == 0:
            vx, vy = inputs["vx_ref"], inputs["vy_ref"]
            ahead = self.dt * np.arange(1, self.n + 1)
            reference = np.vstack([inputs["x_ref"] + vx * ahead, inputs["y_ref"] + vy * ahead])
            speed, heading = math.hypot(vx, vy), math.atan2(vy, vx)
            if self._plan is None:
                guess = np.vstack([np.full(self.n, speed), np.full(self.n, heading)])
            else:
                guess = np.hstack([self._plan[:, 1:], self._plan[:, -1:]])
            started = time.perf_counter()
            plan = np.array(self._solve([inputs["x_meas"], inputs["y_meas"]], reference, speed, self._command[1],
                                        self._obstacles, guess))
            solve_ms = (time.perf_counter() - started) * 1000.0
            self._plan = plan
            self._command = (float(plan[0, 0]), float(plan[1, 0]))
        return {"u1": self._command[0], "u2": self._command[1], "solve_ms": solve_ms}
