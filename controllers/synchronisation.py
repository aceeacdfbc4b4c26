"""Trajectory synchronisation (docs/algorithms.md section 5)."""

from __future__ import annotations

import numpy as np


def synchronise(reference, position, r_low: float, r_high: float, resolution_s: float) -> float:
    """The reference time r* in [r_low, r_high] that minimises |p_car - p_ref(r)|^2,

        r* = argmin over r in [r_low, r_high] of (x_car - x_ref(r))^2 + (y_car - y_ref(r))^2,

    searched on a grid of `resolution_s` (both ends included): a bounded window, forward of
    r_low only, so that the reference never runs backwards nor jumps to a far point of a curvy
    reference. The tracker then follows p_ref(t + tau) with tau = r* - t.
    """
    n = max(1, round((r_high - r_low) / resolution_s))
    times = r_low + (r_high - r_low) * np.arange(n + 1) / n
    x, y = reference.positions(times)
    return float(times[np.argmin(np.square(x - position[0]) + np.square(y - position[1]))])
