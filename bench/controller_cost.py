"""Controller cost: microseconds per step of the sensor, the planner and the tracker together, the
Python blocks beside the native controller FMU.

    python bench/controller_cost.py [--repeat N] [--fmi 2|3]

HEOL and MFPC, each on R1 without an obstacle and with the paper's obstacle (circle (10, 0),
R = 1 m); for the latter, the steps with the obstacle within the sensing range are reported
apart. The controllers are driven in this process by an exact Python model of the plant, with no
plant FMU and no logging, so that only the controllers are timed: the Python blocks' step()
calls, and for the native controller FMU (the scenario's build, set to each case's settings) what
a master pays per step through FMI (fmpy): setting x_meas and y_meas, doStep, reading u1 and u2.
Target for the Python blocks: median <= 20 us without an obstacle in range.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

from cosim.cli import resolve_scenario
from cosim.fmi.fmu import Fmu
from cosim.loop.blocks import controller_blocks
from cosim.loop.scenario import load
from cosim.native import settings
from cosim.native.fmu import cached_fmu


def _in_range(scenario, x: float, y: float) -> bool:
    return any(o.distance((x, y)) <= scenario.avoidance.sensing_range_m for o in scenario.obstacles)


def step_times_ns(scenario) -> tuple[np.ndarray, np.ndarray]:
    """Per-step wall time of the Python sensor + planner + tracker, and whether an obstacle was in range."""
    sensor, planner, tracker = controller_blocks(scenario)
    ts = scenario.simulation.step_s
    x, y = scenario.start_position()
    durations, in_range = [], []
    for k in range(scenario.n_steps + 1):
        t = k * ts
        start = time.perf_counter_ns()
        detected = sensor.step(k, t, {"x_meas": x, "y_meas": y})
        reference = planner.step(k, t, {"x_meas": x, "y_meas": y, **detected})
        command = tracker.step(k, t, {"x_meas": x, "y_meas": y, **reference})
        durations.append(time.perf_counter_ns() - start)
        in_range.append(_in_range(scenario, x, y))
        u1, u2 = command["u1"], command["u2"]
        x, y = x + ts * u1 * math.cos(u2), y + ts * u1 * math.sin(u2)
    return np.array(durations), np.array(in_range)


def native_step_times_ns(scenario, fmu: Fmu) -> tuple[np.ndarray, np.ndarray]:
    """The same for the native controller FMU: set the position, doStep, read u1 and u2."""
    fmu.reset()
    fmu.initialize(0.0, settings.values(scenario))
    io = fmu.step_io(["x_meas", "y_meas"], ["u1", "u2"])
    ts = scenario.simulation.step_s
    x, y = scenario.start_position()
    durations, in_range = [], []
    for k in range(scenario.n_steps + 1):
        start = time.perf_counter_ns()
        io.advance([x, y], k * ts, ts)
        u1, u2 = io.read()
        durations.append(time.perf_counter_ns() - start)
        in_range.append(_in_range(scenario, x, y))
        x, y = x + ts * u1 * math.cos(u2), y + ts * u1 * math.sin(u2)
    return np.array(durations), np.array(in_range)


def _micros(runs, want_in_range: bool) -> np.ndarray:
    return np.concatenate([durations[in_range == want_in_range] for durations, in_range in runs]) / 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="the native FMU's FMI version")
    args = parser.parse_args()
    print(f"{'controller':<10} {'case':<24} {'steps':>6}   {'median [us]':>17}   {'p99 [us]':>17}   {'max [us]':>17}")
    print(f"{'':<10} {'':<24} {'':>6}   {'Python':>8} {'native':>8}   {'Python':>8} {'native':>8}   "
          f"{'Python':>8} {'native':>8}")
    for kind, with_obstacle in (("heol", "heol_nominal"), ("mfpc", "mfpc_nominal")):
        scenario, _ = load(resolve_scenario(with_obstacle))
        cases = [("no obstacle", dataclasses.replace(scenario, obstacles=()), False),
                 ("obstacle, out of range", scenario, False), ("obstacle, in range", scenario, True)]
        with Fmu(cached_fmu(scenario, args.fmi), instance_name="controllers", validate=False) as fmu:
            for label, case, want_in_range in cases:
                python = _micros([step_times_ns(case) for _ in range(args.repeat)], want_in_range)
                native = _micros([native_step_times_ns(case, fmu) for _ in range(args.repeat)], want_in_range)
                figures = [(f(python), f(native)) for f in (np.median, lambda a: np.percentile(a, 99), np.max)]
                cells = "   ".join(f"{a:>8.1f} {b:>8.1f}" for a, b in figures)
                print(f"{kind:<10} {label:<24} {python.size // args.repeat:>6}   {cells}")


if __name__ == "__main__":
    main()
