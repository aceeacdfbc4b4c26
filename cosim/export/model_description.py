"""The controller FMU's model description, finished: pythonfmu and pythonfmu3 write the
variables; this adds what a tool checks and they leave out. Works on the XML element tree they
build, for FMI 2.0 and 3.0 alike:

- a unit on every Real (Float64) variable, and the UnitDefinitions they name;
- outputs that depend on no input within a step (dependencies="": the outputs change only at
  doStep, so a host sees no algebraic loop through the FMU), listed as initial unknowns too;
- the default experiment (start 0, the scenario's stop time and step) and a fixed step size;
- a reproducible instantiation token, and no generation date, so that the same scenario and
  sources give the same description.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

from cosim.export.interface import UNITS, Variable


def finish(root: Element, variables: list[Variable], token: str, stop_time_s: float, step_s: float) -> Element:
    fmi3 = root.get("fmiVersion", "").startswith("3")
    root.set("instantiationToken" if fmi3 else "guid", token)
    root.attrib.pop("generationDateAndTime", None)
    root.find("CoSimulation").set("canHandleVariableCommunicationStepSize", "false")
    _units(root, variables, fmi3)
    _default_experiment(root, stop_time_s, step_s)
    _structure(root, fmi3)
    return root


def _insert_after(root: Element, element: Element, *before: str) -> None:
    """Put `element` right after the last child named in `before` (the schema's order)."""
    index = max((i for i, child in enumerate(root) if child.tag in before), default=-1)
    root.insert(index + 1, element)


def _units(root: Element, variables: list[Variable], fmi3: bool) -> None:
    used = sorted({v.unit for v in variables if v.type == "Real"} | ({"s"} if fmi3 else set()))  # time [s]
    definitions = Element("UnitDefinitions")
    for name in used:
        unit = SubElement(definitions, "Unit", name=name)
        SubElement(unit, "BaseUnit", {base: str(power) for base, power in UNITS[name].items()})
    _insert_after(root, definitions, "ModelExchange", "CoSimulation")
    unit_of = {v.name: v.unit for v in variables if v.type == "Real"}
    for element in root.find("ModelVariables"):
        name = element.get("name")
        if name in unit_of:
            (element if fmi3 else element.find("Real")).set("unit", unit_of[name])


def _default_experiment(root: Element, stop_time_s: float, step_s: float) -> None:
    for old in root.findall("DefaultExperiment"):
        root.remove(old)
    experiment = Element("DefaultExperiment", startTime="0.0", stopTime=repr(stop_time_s), stepSize=repr(step_s))
    _insert_after(root, experiment, "CoSimulation", "UnitDefinitions", "TypeDefinitions", "LogCategories")


def _structure(root: Element, fmi3: bool) -> None:
    structure = root.find("ModelStructure")
    if fmi3:
        for element in structure:
            if element.tag in ("Output", "InitialUnknown"):
                element.set("dependencies", "")
        return
    outputs = structure.find("Outputs")
    initial = SubElement(structure, "InitialUnknowns")
    for unknown in outputs:
        unknown.set("dependencies", "")
        SubElement(initial, "Unknown", index=unknown.get("index"), dependencies="")
