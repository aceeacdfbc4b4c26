"""Back-to-back: the Python controller blocks (model in the loop) and the C controllers
(software in the loop, cosim.native) fed the same measured positions at every step, every
output compared.

The closed loop runs with the Python blocks and the plant FMU as `cosim run` does with the
gauss-seidel schedule (the controllers see the plant's outputs at t_k, the plant steps over
[t_k, t_k+1) with their commands); at each step the C chain is given the same x_meas, y_meas.
Reals must agree bit for bit (a sign of zero included), the mode, n_detected and the two JSON
strings exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cosim.fmi.fmu import Fmu
from cosim.loop.blocks import ControllerChain, plant_parameters
from cosim.native.binding import NativeControllers


@dataclass
class Difference:
    """How one output (`block.signal`) differed over a run."""

    steps: int = 0  # steps at which it differed
    first_k: int | None = None
    worst: float = 0.0  # the largest |python - c| (reals; NaN for a string or a NaN)
    example: tuple | None = None  # (k, python, c) at the first difference


@dataclass
class Comparison:
    steps: int = 0
    compared: int = 0  # values compared
    differences: dict[str, Difference] = field(default_factory=dict)
    modes: set = field(default_factory=set)  # the planner's modes seen
    max_detected: int = 0

    @property
    def equal(self) -> bool:
        return not self.differences

    def worst(self) -> float:
        """The largest difference of a real output (0.0 when all are equal)."""
        return max((d.worst for d in self.differences.values() if not math.isnan(d.worst)), default=0.0)

    def merge(self, other: Comparison) -> None:
        self.steps += other.steps
        self.compared += other.compared
        self.modes |= other.modes
        self.max_detected = max(self.max_detected, other.max_detected)
        for name, d in other.differences.items():
            mine = self.differences.setdefault(name, Difference())
            mine.steps += d.steps
            mine.worst = max(mine.worst, d.worst) if not math.isnan(d.worst) else d.worst
            if mine.example is None:
                mine.first_k, mine.example = d.first_k, d.example


def _same(a, b) -> bool:
    """Equal as the same value: reals bit for bit (-0.0 is not 0.0, NaN is NaN), else ==."""
    if isinstance(a, float) and isinstance(b, float):
        if a == b:
            return a != 0.0 or math.copysign(1.0, a) == math.copysign(1.0, b)
        return a != a and b != b
    return type(a) is type(b) and a == b


def compare_records(k: int, python: dict, native: dict, comparison: Comparison) -> None:
    """Every signal of every block at step k."""
    if python.keys() != native.keys():
        raise AssertionError(f"step {k}: blocks {sorted(python)} in Python, {sorted(native)} in C")
    for block, record in python.items():
        other = native[block]
        if record.keys() != other.keys():
            raise AssertionError(f"step {k}: {block} has {sorted(record)} in Python, {sorted(other)} in C")
        for signal, value in record.items():
            comparison.compared += 1
            if _same(value, other[signal]):
                continue
            d = comparison.differences.setdefault(f"{block}.{signal}", Difference())
            d.steps += 1
            if d.first_k is None:
                d.first_k, d.example = k, (k, value, other[signal])
            gap = abs(value - other[signal]) if isinstance(value, float) and isinstance(other[signal], float) \
                else math.nan
            d.worst = max(d.worst, gap) if not math.isnan(gap) else gap


def run(scenario, fmu_path, library=None, state_check_at: int | None = None) -> Comparison:
    """The scenario's closed loop with the Python blocks and the plant FMU, the C chain fed the
    same positions, compared at every step. state_check_at: a step at which the C chain's state
    is also saved, the next steps run, the state restored and those steps run again, each
    compared with the first time."""
    chain = ControllerChain(scenario)
    native = NativeControllers(scenario, library=library)
    comparison = Comparison()
    ts = scenario.simulation.step_s
    with Fmu(fmu_path, instance_name="plant", validate=False) as plant:
        plant.initialize(0.0, plant_parameters(scenario))
        io = plant.step_io(("u1", "u2"), ("x_meas", "y_meas"))
        saved, replay = None, []
        for k in range(scenario.n_steps + 1):
            x_meas, y_meas = io.read()
            python = chain.step(k, k * ts, {"x_meas": x_meas, "y_meas": y_meas})
            if state_check_at is not None and k == state_check_at:
                saved = native.save()
            c = native.step(k, x_meas, y_meas)
            compare_records(k, python, c, comparison)
            if saved is not None and len(replay) < 200:
                replay.append((k, x_meas, y_meas, c))
            comparison.steps += 1
            comparison.modes.add(c["planner"]["mode"])
            comparison.max_detected = max(comparison.max_detected, int(c["sensor"]["n_detected"]))
            if k < scenario.n_steps:
                command = python["controller"]
                io.advance((command["u1"], command["u2"]), k * ts, ts)
    if saved is not None:
        again = NativeControllers.from_state(saved, library=library)
        native.restore(saved)
        for k, x_meas, y_meas, first in replay:
            for instance in (native, again):
                compare_records(k, first, instance.step(k, x_meas, y_meas), comparison)
    return comparison


def varied_scenario(index: int, seed: int = 7):
    """A scenario for back-to-back checks beyond the robustness campaign's draws, from numpy's
    generator seeded with (seed, index): any reference kind with drawn parameters, any of the
    three C controllers, 1 to 6 obstacles (circles, and convex polygons of 3 to 8 vertices given
    in either orientation) within 1.5 m of the reference, margins from 0 to 0.8 m (0 in a tenth
    of the draws), leads from 0 to 3 m, sensing ranges from 1 to 6 m, a step of 0.005, 0.01 or
    0.02 s, synchronisation on or off, the start on the reference or up to 2 m off it, and the
    perturbed scenarios' wind and noise with fresh seeds. Raises ScenarioError for a draw that
    the scenario rules refuse (a start inside an obstacle)."""
    import json

    import numpy as np

    from cosim.loop.scenario import bundled_scenarios, from_dict, load, to_dict

    rng = np.random.default_rng([seed, index])
    data = json.loads(json.dumps(to_dict(load(bundled_scenarios()["heol_perturbed"])[0])))  # plain data
    kind = ("R1", "line", "lane_change")[int(rng.integers(0, 3))]
    reference = {"kind": kind, "speed_m_per_s": float(rng.uniform(0.5, 2.0))}
    if kind == "R1":
        reference.update(amplitude_m=float(rng.uniform(-4.0, 4.0)), period_s=float(rng.uniform(10.0, 40.0)))
    elif kind == "line":
        reference.update(y_m=float(rng.uniform(-2.0, 2.0)))
    else:
        reference.update(height_m=float(rng.uniform(-5.0, 5.0)), duration_s=float(rng.uniform(5.0, 30.0)))
    step = float(rng.choice([0.005, 0.01, 0.02]))
    data["simulation"].update(step_s=step, stop_time_s=20.0)
    data["reference"] = reference
    controller = ("heol", "mfpc", "pure_pursuit")[int(rng.integers(0, 3))]
    data["controller"] = {"kind": controller}
    if controller == "heol":
        data["controller"]["window_s"] = float(rng.choice([0.3, 0.5, 0.8]))
    elif controller == "mfpc":
        data["controller"].update(window_s=float(rng.choice([0.2, 0.3])), u2_limit_rad=float(rng.uniform(1.2, 1.5)))
    path = from_dict(data)
    obstacles = []
    for _ in range(int(rng.integers(1, 7))):
        x, y, _, _ = path.reference(float(rng.uniform(2.0, 18.0)))
        center = (x + float(rng.uniform(-1.0, 1.0)), y + float(rng.uniform(-1.5, 1.5)))
        size = float(rng.uniform(0.2, 1.3))
        if rng.random() < 0.5:
            obstacles.append({"kind": "circle", "center_m": list(center), "radius_m": size})
        else:
            n = int(rng.integers(3, 9))
            angles = rng.uniform(0.0, 2.0 * math.pi) + 2.0 * math.pi * (np.arange(n) + rng.uniform(-0.3, 0.3, n)) / n
            vertices = [[center[0] + size * math.cos(a), center[1] + size * math.sin(a)] for a in angles]
            obstacles.append({"kind": "polygon", "vertices_m": vertices[::-1] if rng.random() < 0.5 else vertices})
    data["obstacles"] = obstacles
    x0, y0, _, _ = path.reference(0.0)
    if rng.random() < 0.5:
        data["start"] = {"x_m": x0 + float(rng.uniform(-2.0, 2.0)), "y_m": y0 + float(rng.uniform(-2.0, 2.0))}
    margin = 0.0 if rng.random() < 0.1 else float(rng.uniform(0.0, 0.8))
    data["avoidance"] = {"sensing_range_m": float(rng.uniform(1.0, 6.0)), "margin_m": margin,
                         "lead_m": float(rng.uniform(0.0, 3.0))}
    data["synchronisation"] = {"enabled": bool(rng.random() < 0.5), "threshold_m": float(rng.uniform(0.2, 1.0)),
                               "window_s": float(rng.uniform(2.0, 8.0))}
    data["disturbance"]["seed"] = int(rng.integers(0, 2**31))
    data["noise"]["seed"] = int(rng.integers(0, 2**31))
    return from_dict(data, f"back-to-back draw {index}")
