"""The plant block: the DubinsPlant FMU as a simulator block of the master, through fmpy."""

from __future__ import annotations

from typing import Any, Mapping

from cosim.fmu import Fmu

INPUTS = {"u1": "m/s", "u2": "rad", "p_ext": "1"}
OUTPUTS = {"x": "m", "y": "m", "x_meas": "m", "y_meas": "m", "p": "1"}


class PlantBlock:
    """Simulator block over one FMU instance (FMI 2.0 or 3.0, whichever the file is). The
    instance belongs to the caller, who may reuse it for several runs: the block resets it and
    initializes it with the parameters."""

    inputs = INPUTS
    outputs = OUTPUTS
    defaults = {"p_ext": 0.0}

    def __init__(self, fmu: Fmu, parameters: Mapping[str, Any], name: str = "plant", start_time: float = 0.0):
        self.name = name
        self.fmu = fmu
        fmu.reset()
        fmu.initialize(start_time, dict(parameters))
        self._io = fmu.step_io(INPUTS, OUTPUTS)

    def read(self, t: float) -> dict[str, float]:
        return dict(zip(OUTPUTS, self._io.read()))

    def advance(self, t: float, h: float, inputs: Mapping[str, Any]) -> None:
        self._io.advance([inputs["u1"], inputs["u2"], inputs["p_ext"]], t, h)
