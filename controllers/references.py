"""Reference trajectories t -> (x_ref, y_ref, dx_ref/dt, dy_ref/dt) (docs/algorithms.md section 7).

Each is defined for every t (before 0 and after its end too); `positions` evaluates many times
at once, for searches along the reference, element by element as the call does: the sine is
the C library's (math.sin per element, not numpy's vectorised sine, whose last bit may differ),
and powers are products, so that the C model of the controllers (controllers/c/references.c)
computes the same bits."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# Admissible ranges, read by the scenario parser.
POSITIVE = {"min_exclusive": 0.0}


@dataclass(frozen=True)
class Sinusoid:
    """R1 with its defaults: x = v t, y = A sin(2 pi t / P) (the paper's y = 3 sin(pi t / 10))."""

    speed_m_per_s: float = field(default=1.0, metadata=POSITIVE)
    amplitude_m: float = 3.0
    period_s: float = field(default=20.0, metadata=POSITIVE)

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        w = 2.0 * math.pi / self.period_s
        return (self.speed_m_per_s * t, self.amplitude_m * math.sin(w * t),
                self.speed_m_per_s, self.amplitude_m * w * math.cos(w * t))

    def positions(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w = 2.0 * math.pi / self.period_s
        sine = np.fromiter(map(math.sin, (w * t).tolist()), dtype=float, count=len(t))
        return self.speed_m_per_s * t, self.amplitude_m * sine


@dataclass(frozen=True)
class Line:
    """x = v t, y = y0."""

    speed_m_per_s: float = field(default=1.0, metadata=POSITIVE)
    y_m: float = 0.0

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        return self.speed_m_per_s * t, self.y_m, self.speed_m_per_s, 0.0

    def positions(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.speed_m_per_s * t, np.full_like(t, self.y_m)


@dataclass(frozen=True)
class LaneChange:
    """x = v t, y = H (3 s^2 - 2 s^3) with s = t / D clamped to [0, 1]."""

    speed_m_per_s: float = field(default=1.0, metadata=POSITIVE)
    height_m: float = 4.0
    duration_s: float = field(default=20.0, metadata=POSITIVE)

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        s = min(max(t / self.duration_s, 0.0), 1.0)
        inside = 0.0 < t / self.duration_s < 1.0
        dy = self.height_m * 6.0 * s * (1.0 - s) / self.duration_s if inside else 0.0
        return self.speed_m_per_s * t, self.height_m * (3.0 * (s * s) - 2.0 * (s * s * s)), self.speed_m_per_s, dy

    def positions(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.clip(t / self.duration_s, 0.0, 1.0)
        return self.speed_m_per_s * t, self.height_m * (3.0 * (s * s) - 2.0 * (s * s * s))


REFERENCES = {"R1": Sinusoid, "line": Line, "lane_change": LaneChange}
