"""Trajectory synchronisation (docs/algorithms.md section 5) and the junction to the shifted reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.planner import Planner
from controllers.references import LaneChange, Sinusoid
from controllers.synchronisation import synchronise


@pytest.mark.parametrize("position, low, high", [((4.0, -2.0), 0.0, 5.0), ((12.0, -2.5), 3.0, 8.0),
                                                 ((7.0, 1.0), 6.5, 11.0), ((3.0, 3.0), 0.0, 20.0)])
def test_returns_the_bounded_forward_argmin(position, low, high):
    reference = Sinusoid()
    r = synchronise(reference, position, low, high, 0.01)
    assert low <= r <= high
    dense = np.linspace(low, high, 200001)
    x, y = reference.positions(dense)
    distance = np.hypot(x - position[0], y - position[1])
    x_r, y_r, _, _ = reference(r)
    assert math.hypot(x_r - position[0], y_r - position[1]) <= distance.min() + 1e-4


def test_it_never_looks_behind_nor_beyond_its_window():
    reference = Sinusoid()
    # the nearest point of the whole curve is at r = 5 (the crest); a window ahead of it keeps r >= 6
    assert synchronise(reference, (5.0, 3.0), 6.0, 9.0, 0.01) == pytest.approx(6.0)
    # a point that a global search would pick far away (the next crest at r = 25) is out of reach
    assert synchronise(reference, (25.0, 3.0), 0.0, 5.0, 0.01) == pytest.approx(5.0)


def test_the_junction_starts_at_the_car_and_ends_on_the_shifted_reference():
    ts = 0.01
    planner = Planner(LaneChange(), ts, sync_enabled=True, sync_threshold_m=0.5, sync_window_s=5.0)
    start = (2.0, 3.0)
    first = planner.step(0, 0.0, {"x_meas": start[0], "y_meas": start[1], "detected": "[]"})
    assert (first["x_ref"], first["y_ref"]) == pytest.approx(start)
    assert first["mode"] == "rejoin" and first["tau"] > 0.0
    junction = planner.junction.duration
    k_end = math.ceil(junction / ts) + 1
    for k in range(1, k_end + 1):
        out = planner.step(k, k * ts, {"x_meas": 0.0, "y_meas": 0.0, "detected": "[]"})
    x, y, vx, vy = LaneChange()(k_end * ts + out["tau"])
    assert out["mode"] == "tracking" and (out["x_ref"], out["y_ref"], out["vx_ref"]) == pytest.approx((x, y, vx))


def test_no_synchronisation_when_the_car_starts_on_the_reference():
    planner = Planner(Sinusoid(), 0.01, sync_enabled=True)
    out = planner.step(0, 0.0, {"x_meas": 0.1, "y_meas": 0.0, "detected": "[]"})
    assert out["tau"] == 0.0 and out["mode"] == "tracking"
