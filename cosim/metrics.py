"""Metrics of a run, computed from its log and the TRUE position (ALGORITHMS.md section 8)."""

from __future__ import annotations

import numpy as np

from cosim.logfile import Log

SETTLING_S = 2.0  # tracking errors are taken over t >= 2 s


def tracking_error(log: Log) -> np.ndarray:
    """|p - p_ref_active| at each step, from the true position and the planner's active reference."""
    plant, planner = log["/plant"], log["/planner"]
    return np.hypot(plant["x"] - planner["x_ref"], plant["y"] - planner["y_ref"])


def tracking_summary(log: Log) -> dict[str, float]:
    error = tracking_error(log)[log["/plant"]["t"] >= SETTLING_S - 1e-9]
    return {"rms_error_m": float(np.sqrt(np.mean(error**2))), "max_error_m": float(np.max(error))}
