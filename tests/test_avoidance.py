"""Obstacles, danger zones, bypasses (docs/algorithms.md section 6), and obstacles beyond the paper's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.geometry import (
    Circle,
    Polygon,
    bypass_chains,
    polygon_distance,
    polyline_length,
    segment_crosses,
)
from controllers.planner import Planner
from controllers.sensor import ObstacleSensor
from scenario_runs import run_scenario

SQUARE = Polygon(vertices_m=((0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)))


def test_circle_distance():
    circle = Circle(center_m=(10.0, 0.0), radius_m=1.0)
    assert circle.distance((13.0, 4.0)) == pytest.approx(4.0)
    assert circle.distance((10.5, 0.0)) == pytest.approx(-0.5)


@pytest.mark.parametrize("point, expected", [
    ((3.0, 1.0), 1.0),  # beside an edge
    ((5.0, 6.0), 5.0),  # beyond a vertex: distance to the vertex (2, 2)
    ((1.0, 1.5), -0.5),  # inside: minus the distance to the nearest edge
    ((2.0, 1.0), 0.0),  # on the boundary
])
def test_polygon_distance(point, expected):
    assert SQUARE.distance(point) == pytest.approx(expected)


@pytest.mark.parametrize("obstacle", [Circle(center_m=(1.0, 2.0), radius_m=0.7), SQUARE,
                                      Polygon(vertices_m=((0.0, 0.0), (3.0, 0.5), (1.0, 2.0)))])
@pytest.mark.parametrize("margin", [0.0, 0.5])
def test_the_zone_polygon_contains_the_danger_zone(obstacle, margin):
    zone = obstacle.zone_polygon(margin)
    # points at distance `margin` from the obstacle, all around it, are inside or on the polygon
    for angle in np.linspace(0.0, 2.0 * math.pi, 721):
        direction = (math.cos(angle), math.sin(angle))
        lo, hi = 0.0, 20.0  # bisection along the ray from the obstacle's centroid
        centre = obstacle.center_m if isinstance(obstacle, Circle) else tuple(np.mean(obstacle.vertices_m, axis=0))
        for _ in range(60):
            mid = (lo + hi) / 2
            p = (centre[0] + mid * direction[0], centre[1] + mid * direction[1])
            lo, hi = (mid, hi) if obstacle.distance(p) < margin else (lo, mid)
        p = (centre[0] + lo * direction[0], centre[1] + lo * direction[1])
        assert polygon_distance(p, zone) <= 1e-9
    # and it is tight: no vertex farther than 1 % of the radius beyond the zone
    assert max(obstacle.distance(v) for v in zone) <= margin + 0.01 * max(1.0, margin)


def test_a_bypass_clears_the_zone_and_the_shorter_side_is_taken():
    obstacle = Circle(center_m=(5.0, 0.3), radius_m=1.0)  # off-centre: the sides differ
    zone = obstacle.zone_polygon(0.5)
    a, b = (2.0, 0.0), (8.0, 0.0)
    left, right = bypass_chains(a, b, zone)
    for path in (left, right):
        assert path[0] == a and path[-1] == b
        assert not any(segment_crosses(p, q, zone) for p, q in zip(path, path[1:]))
        samples = [(p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])) for p, q in zip(path, path[1:])
                   for s in np.linspace(0, 1, 20)]
        assert min(obstacle.distance(p) for p in samples) >= 0.5 - 1e-9
    assert max(p[1] for p in left) > 1.0 and min(p[1] for p in right) < -1.0  # left is +y of travel along +x
    assert polyline_length(right) < polyline_length(left)  # the centre is above the line: right is shorter
    # the planner picks it
    planner = Planner(_line_reference(), 0.01, margin_m=0.5, side="shorter", lead_m=1.0)
    sensor = ObstacleSensor([obstacle], 4.0)
    modes = _drive(planner, sensor, 1200)
    assert "bypass_right" in modes and "bypass_left" not in modes


def _line_reference():
    from controllers.references import Line

    return Line()


def _drive(planner, sensor, n, ts=0.01):
    """The planner and sensor with a car that follows the active reference exactly."""
    modes, x, y = [], 0.0, 0.0
    for k in range(n):
        detected = sensor.step(k, k * ts, {"x_meas": x, "y_meas": y})
        out = planner.step(k, k * ts, {"x_meas": x, "y_meas": y, **detected})
        modes.append(out["mode"])
        x, y = out["x_ref"], out["y_ref"]
    return modes


def test_the_sensor_reports_an_obstacle_at_the_sensing_range_only():
    sensor = ObstacleSensor([Circle(center_m=(10.0, 0.0), radius_m=1.0)], 4.0)
    assert sensor.step(0, 0.0, {"x_meas": 4.9, "y_meas": 0.0})["n_detected"] == 0.0
    report = sensor.step(1, 0.01, {"x_meas": 5.0, "y_meas": 0.0})
    assert report["n_detected"] == 1.0 and '"id": 0' in report["detected"]
    assert sensor.step(2, 0.02, {"x_meas": 0.0, "y_meas": 0.0})["n_detected"] == 1.0  # stays known


HEOL = """
[simulation]
stop_time_s = 25.0
[controller]
kind = "heol"
[noise]
std_m = 0.1
[avoidance]
margin_m = 0.5
"""

PLACES = {
    "off-the-path": ('[[obstacles]]\ncenter_m = [10.0, 4.0]\nradius_m = 1.0\n', 0),
    "at-the-crest": ('[[obstacles]]\ncenter_m = [5.0, 3.0]\nradius_m = 1.0\n', 1),
    "two-in-a-row": ('[[obstacles]]\ncenter_m = [5.0, 3.0]\nradius_m = 0.8\n'
                     '[[obstacles]]\ncenter_m = [14.0, -2.4]\nradius_m = 0.8\n', 2),
    "overlapping-pair": ('[[obstacles]]\ncenter_m = [9.5, 0.5]\nradius_m = 0.6\n'
                         '[[obstacles]]\ncenter_m = [10.7, -0.7]\nradius_m = 0.6\n', 1),
    "polygon": ('[[obstacles]]\nkind = "polygon"\nvertices_m = [[9.0, -0.5], [11.0, -1.0], [10.5, 1.0], [9.5, 1.2]]\n', 1),
}


def test_a_bypass_with_no_lead_leaves_and_rejoins_just_outside_the_zone(tmp_path, fmus):
    from cosim.loop.scenario import Avoidance

    log, metrics = run_scenario(tmp_path, "heol_nominal", fmus, label="no-lead",
                                avoidance=Avoidance(sensing_range_m=4.0, margin_m=0.5, lead_m=0.0))
    assert not metrics.collision and metrics.min_clearance_m > 0.4
    assert {"bypass_left", "bypass_right"} & set(log["/planner"]["mode"])


@pytest.mark.parametrize("place", PLACES)
@pytest.mark.parametrize("controller", ["heol", "mfpc"])
def test_obstacles_elsewhere_are_handled(tmp_path, fmus, place, controller):
    obstacles, n_bypasses = PLACES[place]
    text = HEOL.replace('kind = "heol"', f'kind = "{controller}"') + obstacles
    log, metrics = run_scenario(tmp_path, place, fmus, text=text)
    assert not metrics.collision
    modes = np.array(log["/planner"]["mode"])
    starts = np.flatnonzero((modes[1:] != "tracking") & (modes[:-1] == "tracking"))
    assert len(starts) == n_bypasses
    if controller == "heol":
        assert metrics.min_clearance_m >= 0.5 - 0.1
    assert modes[-1] == "tracking"
    error = np.hypot(log["/plant"]["x"] - log["/planner"]["x_ref"], log["/plant"]["y"] - log["/planner"]["y_ref"])
    assert error[-100:].max() < (0.15 if controller == "heol" else 0.3)  # back on the reference at the end
