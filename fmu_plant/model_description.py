"""The DubinsPlant variables, and the FMI 2.0 and FMI 3.0 model descriptions written from them.

The names, value references, units and start values below are a contract: the C model
(``c/model.h``) uses the same value references, and the master, the scenarios and the logs use
the same names.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

C_SOURCES = Path(__file__).parent / "c"
MODEL_IDENTIFIER = "DubinsPlant"
MODEL_SOURCES = ("model.c", "instance.c")
HEADERS = ("model.h", "instance.h")
START_TIME_S = 0.0
STOP_TIME_S = 20.0
STEP_SIZE_S = 0.01

DESCRIPTION = (
    "Dubins car with crosswind mismatch: dx/dt = u1 cos(u2), dy/dt = u1 (1 + p) sin(u2), "
    "p piecewise constant and uniform in [-p_amplitude, p_amplitude], plus p_ext; "
    "exact integration with inputs held over the step"
)


@dataclass(frozen=True)
class Variable:
    name: str
    value_reference: int
    type: str  # "Float64" or "Int32"
    causality: str  # "independent", "input", "output" or "parameter"
    unit: str | None
    start: float | int | None
    description: str

    @property
    def variability(self) -> str:
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Float64" else "discrete"

    @property
    def initial(self) -> str | None:
        return {"output": "calculated", "parameter": "exact"}.get(self.causality)


VARIABLES: tuple[Variable, ...] = (
    Variable("time", 0, "Float64", "independent", "s", None, "Simulation time"),
    Variable("u1", 1, "Float64", "input", "m/s", 0.0, "Linear speed"),
    Variable("u2", 2, "Float64", "input", "rad", 0.0, "Heading: angle from the x axis to the velocity"),
    Variable("p_ext", 3, "Float64", "input", "1", 0.0, "External mismatch, added to the internal one"),
    Variable("x", 4, "Float64", "output", "m", None, "True position, x"),
    Variable("y", 5, "Float64", "output", "m", None, "True position, y"),
    Variable(
        "x_meas", 6, "Float64", "output", "m", None,
        "Measured x: x plus Gaussian noise of standard deviation noise_std, "
        "one fresh sample per communication point",
    ),
    Variable(
        "y_meas", 7, "Float64", "output", "m", None,
        "Measured y: y plus Gaussian noise of standard deviation noise_std, "
        "one fresh sample per communication point",
    ),
    Variable("p", 8, "Float64", "output", "1", None, "Mismatch p_int + p_ext in force during the coming step"),
    Variable("x0", 9, "Float64", "parameter", "m", 0.0, "Initial x"),
    Variable("y0", 10, "Float64", "parameter", "m", 0.0, "Initial y"),
    Variable(
        "p_amplitude", 11, "Float64", "parameter", "1", 0.0,
        "Amplitude a of the internal mismatch, uniform in [-a, a]; 0 switches it off",
    ),
    Variable(
        "p_hold", 12, "Float64", "parameter", "s", 1.0,
        "Hold time of the internal mismatch: a new value at start + k p_hold",
    ),
    Variable("noise_std", 13, "Float64", "parameter", "m", 0.0, "Standard deviation of the position noise"),
    Variable("p_seed", 14, "Int32", "parameter", None, 1, "Seed of the mismatch generator (SplitMix64)"),
    Variable("noise_seed", 15, "Int32", "parameter", None, 2, "Seed of the noise generator (SplitMix64)"),
)

BY_NAME = {v.name: v for v in VARIABLES}

# SI units as products of base units, for UnitDefinitions.
UNITS = {
    "1": {},
    "m": {"m": "1"},
    "m/s": {"m": "1", "s": "-1"},
    "rad": {"rad": "1"},
    "s": {"s": "1"},
}

# Direct feedthrough: p = p_int + p_ext, with dp/dp_ext = 1. No other output
# depends on an input at the same instant.
FEEDTHROUGH = {"p": "p_ext"}


def instantiation_token() -> str:
    """The token (GUID) defined in model.h, which the C code checks at instantiation."""
    text = (C_SOURCES / "model.h").read_text()
    return re.search(r'#define DUBINS_INSTANTIATION_TOKEN "(\{[^"]+\})"', text).group(1)


def _format(value: float | int) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


def _unit_definitions(parent: ET.Element) -> None:
    units = ET.SubElement(parent, "UnitDefinitions")
    for name, exponents in UNITS.items():
        ET.SubElement(ET.SubElement(units, "Unit", name=name), "BaseUnit", exponents)


def _common_header(root: ET.Element) -> None:
    _unit_definitions(root)
    categories = ET.SubElement(root, "LogCategories")
    ET.SubElement(categories, "Category", name="logStatusError", description="Errors: each names the bad argument or call")
    ET.SubElement(
        root, "DefaultExperiment",
        startTime=_format(START_TIME_S), stopTime=_format(STOP_TIME_S), stepSize=_format(STEP_SIZE_S),
    )


def _attributes(v: Variable) -> dict[str, str]:
    attributes = {"name": v.name, "valueReference": str(v.value_reference), "causality": v.causality,
                  "variability": v.variability}
    if v.initial is not None:
        attributes["initial"] = v.initial
    attributes["description"] = v.description
    return attributes


def _to_bytes(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def fmi2_model_description(version: str, layer_source: str = "fmi2.c") -> bytes:
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="2.0", modelName=MODEL_IDENTIFIER, guid=instantiation_token(), description=DESCRIPTION,
        version=version, generationTool=f"dubins-cosim {version}", variableNamingConvention="flat",
        numberOfEventIndicators="0",
    )
    cs = ET.SubElement(
        root, "CoSimulation",
        modelIdentifier=MODEL_IDENTIFIER, canHandleVariableCommunicationStepSize="true",
        canNotUseMemoryManagementFunctions="true", canGetAndSetFMUstate="true", canSerializeFMUstate="true",
    )
    files = ET.SubElement(cs, "SourceFiles")
    for name in (*MODEL_SOURCES, layer_source):
        ET.SubElement(files, "File", name=name)
    _common_header(root)
    variables = ET.SubElement(root, "ModelVariables")
    index = {}
    for i, v in enumerate(VARIABLES, start=1):
        index[v.name] = i
        element = ET.SubElement(variables, "ScalarVariable", _attributes(v))
        typed = ET.SubElement(element, "Real" if v.type == "Float64" else "Integer")
        if v.unit is not None:
            typed.set("unit", v.unit)
        if v.start is not None:
            typed.set("start", _format(v.start))
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.SubElement(structure, "InitialUnknowns")
    for v in VARIABLES:
        if v.causality == "output":
            source = FEEDTHROUGH.get(v.name)
            ET.SubElement(
                outputs, "Unknown", index=str(index[v.name]),
                dependencies=str(index[source]) if source else "",
                dependenciesKind="constant" if source else "",
            )
            ET.SubElement(initial, "Unknown", index=str(index[v.name]))
    return _to_bytes(root)


def fmi3_model_description(version: str) -> bytes:
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="3.0", modelName=MODEL_IDENTIFIER, instantiationToken=instantiation_token(),
        description=DESCRIPTION, version=version, generationTool=f"dubins-cosim {version}",
        variableNamingConvention="flat",
    )
    ET.SubElement(
        root, "CoSimulation",
        modelIdentifier=MODEL_IDENTIFIER, canHandleVariableCommunicationStepSize="true",
        canGetAndSetFMUState="true", canSerializeFMUState="true", hasEventMode="false",
    )
    _common_header(root)
    variables = ET.SubElement(root, "ModelVariables")
    for v in VARIABLES:
        element = ET.SubElement(variables, v.type, _attributes(v))
        if v.unit is not None:
            element.set("unit", v.unit)
        if v.start is not None:
            element.set("start", _format(v.start))
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in VARIABLES if v.causality == "output"]
    for v in outputs:
        source = FEEDTHROUGH.get(v.name)
        ET.SubElement(
            structure, "Output", valueReference=str(v.value_reference),
            dependencies=str(BY_NAME[source].value_reference) if source else "",
            dependenciesKind="constant" if source else "",
        )
    for v in outputs:
        ET.SubElement(structure, "InitialUnknown", valueReference=str(v.value_reference))
    return _to_bytes(root)


def fmi3_build_description(layer_source: str = "fmi3.c") -> bytes:
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=MODEL_IDENTIFIER)
    files = ET.SubElement(configuration, "SourceFileSet", language="C99")
    for name in (*MODEL_SOURCES, layer_source):
        ET.SubElement(files, "SourceFile", name=name)
    ET.SubElement(configuration, "Library", name="m", description="C math library (libm)")
    return _to_bytes(root)
