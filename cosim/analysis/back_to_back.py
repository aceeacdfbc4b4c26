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
