"""Controller cost: microseconds per step of the sensor, the planner and the tracker together.

    python bench/controller_cost.py [--repeat N]

HEOL and MFPC, each on R1 without an obstacle and with the paper's obstacle (circle (10, 0),
R = 1 m); for the latter, the steps with the obstacle within the sensing range are reported
apart. The blocks are driven in this process by an exact Python model of the plant, with no
FMU and no logging, so that only the controllers are timed. Target: median <= 20 us without
an obstacle in range.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

from cosim.cli import resolve_scenario
from cosim.loop.scenario import load
from cosim.loop.blocks import controller_blocks


def step_times_ns(scenario) -> tuple[np.ndarray, np.ndarray]:
    """Per-step wall time of sensor + planner + tracker, and whether an obstacle was in range."""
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
        in_range.append(any(o.distance((x, y)) <= scenario.avoidance.sensing_range_m for o in scenario.obstacles))
        u1, u2 = command["u1"], command["u2"]
        x, y = x + ts * u1 * math.cos(u2), y + ts * u1 * math.sin(u2)
    return np.array(durations), np.array(in_range)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(f"{'controller':<10} {'case':<24} {'median [us]':>11} {'p99 [us]':>9} {'max [us]':>9} {'steps':>6}")
    for kind, with_obstacle in (("heol", "heol_nominal"), ("mfpc", "mfpc_nominal")):
        scenario, _ = load(resolve_scenario(with_obstacle))
        cases = [("no obstacle", dataclasses.replace(scenario, obstacles=()), False),
                 ("obstacle, out of range", scenario, False), ("obstacle, in range", scenario, True)]
        for label, case, want_in_range in cases:
            samples = []
            for _ in range(args.repeat):
                durations, in_range = step_times_ns(case)
                samples.append(durations[in_range == want_in_range])
            micros = np.concatenate(samples) / 1000.0
            print(f"{kind:<10} {label:<24} {np.median(micros):>11.1f} {np.percentile(micros, 99):>9.1f} "
                  f"{micros.max():>9.1f} {micros.size // args.repeat:>6}")


if __name__ == "__main__":
    main()
