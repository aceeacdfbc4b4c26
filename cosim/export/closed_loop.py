"""`cosim export`: a scenario out of Python. It writes the controller FMUs (FMI 2.0 and 3.0,
cosim.export.controller_fmu) and DIR/<scenario>.ssp, an SSP 1.0 archive of the closed loop:
the plant FMU and the controller FMU of the scenario's FMI version as components, their
connections (measured position to the controller, u1 and u2 to the plant), the plant's
parameter values (start position, disturbance, noise, seeds) and the default experiment with
the step in libcosim's annotation.

The controller comes first in the archive: a master that steps components in that order with
fresh values (our gauss-seidel) gives the scenario run's plant signals; one that exchanges
values at communication points (libcosim, our jacobi) gives those of `schedule = "jacobi"`.
"""

from __future__ import annotations

from pathlib import Path

from fmpy import read_model_description

from cosim.export.controller_fmu import build as build_controller
from cosim.export.interface import UNITS
from cosim.fmi.block import unit_of
from cosim.fmi.fmu import KINDS
from cosim.loop.blocks import plant_parameters
from cosim.loop.scenario import Scenario
from cosim.ssp.ssd import Component, Connector, Link, Parameter, SystemStructure, write_ssp
from fmu_plant.build import cached_fmu

LINKS = (("plant", "x_meas", "controller", "x_meas"), ("plant", "y_meas", "controller", "y_meas"),
         ("controller", "u1", "plant", "u1"), ("controller", "u2", "plant", "u2"))


def connectors(md) -> list[Connector]:
    """The inputs and outputs of an FMU (md: its model description) as SSD connectors, with
    their types and units."""
    found = []
    for v in md.modelVariables:
        if v.causality in ("input", "output"):
            kind = KINDS[v.type]
            found.append(Connector(v.name, v.causality, kind, unit_of(v) if kind == "Real" else None))
    return found


def plant_component(scenario: Scenario, fmu: Path, source: str) -> Component:
    md = read_model_description(str(fmu))
    variables = {v.name: v for v in md.modelVariables}
    parameters = []
    for name, value in plant_parameters(scenario).items():
        v = variables[name]
        if KINDS[v.type] == "Real":
            parameters.append(Parameter(name, "Real", repr(float(value)), unit_of(v)))
        else:
            parameters.append(Parameter(name, "Integer", str(int(value))))
    return Component("plant", source, connectors(md), parameters)


def export(scenario: Scenario, scenario_text: str, out_dir: Path, progress=None) -> dict[str, Path]:
    """Write the controller FMUs and the SSP archive; the paths written, by kind."""
    out_dir = Path(out_dir)
    written = {f"controller_fmi{v}": build_controller(scenario, scenario_text, out_dir, v) for v in (2, 3)}
    version = scenario.simulation.fmi_version
    plant = cached_fmu(version, log=progress)
    controller = written[f"controller_fmi{version}"]
    sources = {"plant": f"resources/{plant.name}", "controller": f"resources/{controller.name}"}
    system = SystemStructure(
        name=scenario.name,
        components=[Component("controller", sources["controller"], connectors(read_model_description(str(controller)))),
                    plant_component(scenario, plant, sources["plant"])],
        connections=[Link(*link) for link in LINKS],
        stop_time_s=scenario.simulation.stop_time_s,
        step_s=scenario.simulation.step_s,
        units={unit: UNITS[unit] for unit in ("m", "m/s", "rad", "s", "1/s", "1")},
    )
    written["ssp"] = write_ssp(out_dir / f"{scenario.name}.ssp", system,
                               {sources["plant"]: plant, sources["controller"]: controller})
    return written
