"""Model in the loop against software in the loop: the Python controller blocks and the native
controller FMU, through its FMI interface (fmpy), on the same closed loop.

The loop runs with the Python blocks and the plant FMU as `cosim run` does with the
gauss-seidel schedule (cosim/analysis/back_to_back.py does the same with the C model through
ctypes); at each step k the FMU is given the same measured position, stepped from t_k, and its
outputs, which are step k's, are compared with the blocks': a real within the tolerance, the
mode and n_detected equal, the JSON strings equal. The FMU runs as it is, at its start values
(the scenario's, for the scenario's own FMU): what a tool would run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from cosim.analysis.compare import DEFAULT_ATOL as DEFAULT_TOLERANCE  # on reals, as cosim compare's
from cosim.fmi.fmu import Fmu
from cosim.loop.blocks import ControllerChain, plant_parameters
from cosim.loop.scenario import Scenario
from cosim.native import settings

OUTPUTS = [name for name, _, _, _ in settings.OUTPUTS]
REALS = [name for name, kind, _, _ in settings.OUTPUTS if kind == "Real"]
OTHERS = [name for name in OUTPUTS if name not in REALS]


@dataclass
class OutputDifference:
    """One output over the run."""

    name: str
    kind: str  # "Real", "Integer" or "String"
    compared: int = 0  # steps compared (0: the Python blocks do not have it)
    worst: float = 0.0  # the largest |python - fmu| for a real; steps that differ otherwise
    first_k: int | None = None  # the first step beyond the tolerance (differing, for the others)
    example: tuple | None = None  # (python, fmu) at first_k

    @property
    def ok(self) -> bool:
        return self.first_k is None


@dataclass
class Report:
    scenario: str
    fmi_version: int
    tolerance: float
    step_s: float
    steps: int = 0
    outputs: dict[str, OutputDifference] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(d.ok for d in self.outputs.values())


def python_values(records: dict[str, dict]) -> dict:
    """The blocks' outputs at a step as the FMU gives them: mode as its integer, n_detected an integer."""
    values = {**records["sensor"], **records["planner"], **records["controller"]}
    values["mode"] = settings.MODES.index(values["mode"])
    values["n_detected"] = int(values["n_detected"])
    return {name: values[name] for name in OUTPUTS if name in values}


def _compare(d: OutputDifference, k: int, python, fmu, tolerance: float) -> None:
    d.compared += 1
    if d.kind == "Real":
        gap = 0.0 if (python == fmu or (math.isnan(python) and math.isnan(fmu))) else abs(python - fmu)
        if math.isnan(gap):
            gap = math.inf
        d.worst = max(d.worst, gap)
        beyond = not gap <= tolerance
    else:
        beyond = python != fmu
        d.worst += beyond
    if beyond and d.first_k is None:
        d.first_k, d.example = k, (python, fmu)


def run(scenario: Scenario, plant_fmu: Path, controller_fmu: Path, tolerance: float = DEFAULT_TOLERANCE,
        validate: bool = False) -> Report:
    """The scenario's closed loop with the Python blocks, the FMU fed the same positions
    (validate: check the controller FMU's model description against the FMI schema)."""
    chain = ControllerChain(scenario)
    ts = scenario.simulation.step_s
    report = Report(scenario.name, scenario.simulation.fmi_version, tolerance, ts)
    kinds = {name: kind for name, kind, _, _ in settings.OUTPUTS}
    report.outputs = {name: OutputDifference(name, kinds[name]) for name in OUTPUTS}
    with Fmu(plant_fmu, instance_name="plant", validate=False) as plant, \
            Fmu(controller_fmu, instance_name="controllers", validate=validate) as controllers:
        plant.initialize(0.0, plant_parameters(scenario))
        controllers.initialize(0.0, {})
        plant_io = plant.step_io(("u1", "u2"), ("x_meas", "y_meas"))
        controller_io = controllers.step_io(("x_meas", "y_meas"), REALS)
        for k in range(scenario.n_steps + 1):
            x_meas, y_meas = plant_io.read()
            python = python_values(chain.step(k, k * ts, {"x_meas": x_meas, "y_meas": y_meas}))
            controller_io.advance((x_meas, y_meas), k * ts, ts)
            fmu = dict(zip(REALS, controller_io.read()))
            fmu.update((name, controllers.get(name)) for name in OTHERS)
            for name, value in python.items():
                _compare(report.outputs[name], k, value, fmu[name], tolerance)
            report.steps += 1
            if k < scenario.n_steps:
                plant_io.advance((python["u1"], python["u2"]), k * ts, ts)
    return report


def format_report(report: Report) -> str:
    lines = [f"b2b {report.scenario} (FMI {report.fmi_version}): the Python blocks against the native controller FMU, "
             f"{report.steps} steps, tolerance {report.tolerance:g} on reals (integers and strings equal)",
             f"  {'output':<12} {'largest difference':>18}  {'first step beyond':>17}  result"]
    for d in report.outputs.values():
        if not d.compared:
            lines.append(f"  {d.name:<12} {'(not an output of the Python tracker)':>38}")
            continue
        worst = f"{d.worst:.3g}" if d.kind == "Real" else f"{int(d.worst)} steps"
        first = "-" if d.first_k is None else str(d.first_k)
        lines.append(f"  {d.name:<12} {worst:>18}  {first:>17}  {'ok' if d.ok else 'OUTSIDE'}")
    bad = [d for d in report.outputs.values() if not d.ok]
    if bad:
        first = min(bad, key=lambda d: d.first_k)
        lines.append(f"OUTSIDE tolerance: first at step {first.first_k} (t = {first.first_k * report.step_s:.2f} s), "
                     f"{first.name}: Python {first.example[0]!r}, FMU {first.example[1]!r}")
    else:
        lines.append("within tolerance")
    return "\n".join(lines)
