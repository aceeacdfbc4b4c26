"""The plant block: the DubinsPlant FMU as a simulator block of the master, through fmpy."""

from __future__ import annotations

from typing import Any, Mapping

from cosim.fmu import Fmu

INPUTS = {"u1": "m/s", "u2": "rad", "p_ext": "1"}
OUTPUTS = {"x": "m", "y": "m", "x_meas": "m", "y_meas": "m", "p": "1"}
POSITION_BOUND_M = 1e6  # a car farther than this from the origin has diverged: the run stops


class DivergedError(RuntimeError):
    """The plant's position left POSITION_BOUND_M: the run stops there, with this message."""


class PlantBlock:
    """Simulator block over one FMU instance (FMI 2.0 or 3.0, whichever the file is). The
    instance belongs to the caller, who may reuse it for several runs: the block resets it and
    initializes it with the parameters."""

    inputs = INPUTS
    outputs = OUTPUTS
    defaults = {"u1": 0.0, "u2": 0.0, "p_ext": 0.0}  # u1, u2: before a controller has spoken (jacobi)

    def __init__(self, fmu: Fmu, parameters: Mapping[str, Any], name: str = "plant", start_time: float = 0.0):
        self.name = name
        self.fmu = fmu
        fmu.reset()
        fmu.initialize(start_time, dict(parameters))
        self._io = fmu.step_io(INPUTS, OUTPUTS)

    def read(self, t: float) -> dict[str, float]:
        x, y, *rest = values = self._io.read()
        if not (abs(x) <= POSITION_BOUND_M and abs(y) <= POSITION_BOUND_M):  # NaN fails too
            name, value = ("x", x) if not abs(x) <= POSITION_BOUND_M else ("y", y)
            raise DivergedError(f"signal {name} = {value:g} m is beyond the bound of {POSITION_BOUND_M:g} m: "
                                "the closed loop diverged")
        return dict(zip(OUTPUTS, values))

    def advance(self, t: float, h: float, inputs: Mapping[str, Any]) -> None:
        self._io.advance([inputs["u1"], inputs["u2"], inputs["p_ext"]], t, h)
