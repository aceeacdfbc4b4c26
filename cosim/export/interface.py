"""What a controller FMU shows its host, and what it runs: its variables, drawn from the
scenario's blocks and settings, and the core that steps those blocks at each doStep.

This module travels inside the FMU with `controllers/` and `cosim/loop/` and imports neither
fmpy nor pythonfmu: the FMI 2.0 and 3.0 slave classes (slave_fmi2.py, slave_fmi3.py) only
register these variables with their library and forward the calls.

At doStep(t_k, h) the core steps the sensor, planner and tracker from the inputs set at t_k;
the outputs, read after the step, are those of step k. A host that exchanges values at every
communication point (libcosim's fixed-step algorithm) thus feeds the plant u(t_k) at t_k+1:
the master's `jacobi` schedule. Before the first step the outputs are their start values,
u1 = u2 = 0.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass

from cosim.loop.blocks import ControllerChain, controller_blocks
from cosim.loop.scenario import Scenario, from_dict, parse, to_dict

MODES = ("tracking", "bypass_left", "bypass_right", "rejoin")  # the planner's mode, as an integer
MODE_TEXT = "Planner mode: " + ", ".join(f"{i} {mode}" for i, mode in enumerate(MODES))
INPUTS = {"x_meas": ("m", "Measured x position of the car"), "y_meas": ("m", "Measured y position of the car")}
NOT_EXPORTED = ("detected", "path")  # JSON strings between blocks, for the log only
SETTINGS = ("controller", "avoidance", "synchronisation")  # the scenario tables a host may set
INTEGERS = ("mode", "n_detected")
# a setting's unit from the end of its name (scenario keys carry their SI unit)
SUFFIX_UNITS = (("_m_per_s", "m/s"), ("_per_s", "1/s"), ("_rad", "rad"), ("_m", "m"), ("_s", "s"))
UNITS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "1/s": {"s": -1}, "rad": {"rad": 1}, "s": {"s": 1}, "1": {}}


@dataclass(frozen=True)
class Variable:
    name: str
    type: str  # "Real", "Integer" or "Boolean"
    causality: str  # "input", "output" or "parameter"
    unit: str  # a key of UNITS ("" for a Boolean)
    description: str
    start: float | int | bool


def setting_unit(key: str) -> str:
    for suffix, unit in SUFFIX_UNITS:
        if key.endswith(suffix):
            return unit
    return "1"


def settings(scenario: Scenario) -> list[Variable]:
    """The numbers and switches of the controller, avoidance and synchronisation tables, as
    parameters named `table.key` (the scenario file's names), starting at the scenario's values."""
    found = []
    for table in SETTINGS:
        part = getattr(scenario, table)
        for f in dataclasses.fields(part):
            value = getattr(part, f.name)
            if isinstance(value, bool):
                found.append(Variable(f"{table}.{f.name}", "Boolean", "parameter", "", f"[{table}] {f.name}", value))
            elif isinstance(value, int):
                found.append(Variable(f"{table}.{f.name}", "Integer", "parameter", "1", f"[{table}] {f.name}", value))
            elif isinstance(value, float):
                found.append(Variable(f"{table}.{f.name}", "Real", "parameter", setting_unit(f.name),
                                      f"[{table}] {f.name}", value))
    return found


def with_settings(scenario: Scenario, values: dict) -> Scenario:
    """The scenario with settings (names `table.key`, as settings() gives them) set to values,
    checked as the scenario file's keys are (a bad value raises ScenarioError naming it)."""
    data = json.loads(json.dumps(to_dict(scenario)))  # plain data, as a scenario file gives
    for name, value in values.items():
        table, key = name.split(".")
        data[table][key] = value
    return from_dict(data, "parameters")


def interface(scenario: Scenario) -> list[Variable]:
    """The FMU's variables: the measured position in; every output of the sensor, the planner
    and the tracker out (but the JSON strings), mode as an integer; the settings as parameters."""
    variables = [Variable(name, "Real", "input", unit, text, 0.0) for name, (unit, text) in INPUTS.items()]
    for block in controller_blocks(scenario):
        for signal, unit in block.outputs.items():
            if signal in NOT_EXPORTED:
                continue
            kind = "Integer" if signal in INTEGERS else "Real"
            text = MODE_TEXT if signal == "mode" else f"{block.name} output"
            variables.append(Variable(signal, kind, "output", unit or "1", text, 0 if kind == "Integer" else 0.0))
    return variables + settings(scenario)


class ControllerCore:
    """The scenario's blocks behind an FMU: values by variable name, set and read by the host;
    start() builds the blocks with the parameters' values, step() runs one communication step."""

    def __init__(self, scenario_text: str, origin: str = "scenario.toml"):
        self.scenario = parse(scenario_text, origin)
        self.variables = interface(self.scenario)
        self.values = {v.name: v.start for v in self.variables}
        self.step_s = self.scenario.simulation.step_s
        self.chain = None

    def start(self) -> None:
        """Build fresh blocks from the scenario with the parameters as set (checked as the
        scenario file's keys are: a bad value raises ScenarioError naming it)."""
        values = {v.name: self.values[v.name] for v in self.variables if v.causality == "parameter"}
        self.chain = ControllerChain(with_settings(self.scenario, values))

    def step(self, current_time: float, step_size: float) -> None:
        """Step the blocks at t_k = k step_s, k the step index of current_time."""
        k = round(current_time / self.step_s)
        if not math.isclose(step_size, self.step_s, rel_tol=1e-9) or abs(current_time - k * self.step_s) > 1e-9:
            raise ValueError(f"the controllers are sampled every {self.step_s} s: a step of {step_size} s "
                             f"from t = {current_time} s is not one of their steps")
        position = {name: float(self.values[name]) for name in INPUTS}
        for record in self.chain.step(k, k * self.step_s, position).values():
            for signal, value in record.items():
                if signal in self.values and signal not in INPUTS:
                    self.values[signal] = MODES.index(value) if signal == "mode" else value
        for name in INTEGERS:
            self.values[name] = int(self.values[name])
