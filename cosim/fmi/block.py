"""A co-simulation FMU as a simulator block of the master, through fmpy: any FMU (FMI 2.0 or
3.0, whichever the file is), its inputs and outputs (and, if asked, its locals) as signals
named as in its model description, with the units it declares ("1" where it declares none).

Real variables go through preallocated direct calls (cosim.fmi.fmu.StepIO), integer, boolean
and string outputs too (cosim.fmi.fmu.TypedReader: booleans read as 0 or 1, strings as str);
integer and boolean inputs through fmpy's typed calls.
"""

from __future__ import annotations

from typing import Any, Mapping

from cosim.errors import FmuError
from cosim.fmi.fmu import KINDS, Fmu


class BoundError(RuntimeError):
    """An output left the bound given for it: the run stops there, with this message."""


def declared_unit(variable) -> str | None:
    """The variable's unit, or its declared type's; None when neither says."""
    return variable.unit or (variable.declaredType.unit if variable.declaredType is not None else None)


def unit_of(variable) -> str:
    """The variable's unit, or "1" (dimensionless) when it declares none."""
    return declared_unit(variable) or "1"


def signals(fmu: Fmu, causalities: tuple[str, ...]) -> dict[str, str]:
    """The FMU's scalar variables of these causalities, name -> unit, in description order."""
    chosen = {}
    for v in fmu.model_description.modelVariables:
        if v.causality not in causalities:
            continue
        if v.type not in KINDS or v.dimensions:
            raise FmuError(f"{fmu.path.name}: variable {v.name} is of type {v.type}"
                           f"{' (an array)' if v.dimensions else ''}, which the master does not exchange")
        chosen[v.name] = unit_of(v)
    return chosen


class FmuBlock:
    """Simulator block over one FMU instance. The instance belongs to the caller, who may reuse
    it for several runs: the block resets it and initializes it with the parameters.

    inputs, outputs: name -> unit; by default every input, and every output (plus every local
    when `locals` is true), of the model description. An input takes its start value until
    something is connected to it (`defaults`). bounds: output name -> the largest magnitude it
    may reach; beyond it (or NaN) the run stops with a BoundError."""

    def __init__(self, fmu: Fmu, name: str, parameters: Mapping[str, Any] | None = None, start_time: float = 0.0,
                 inputs: Mapping[str, str] | None = None, outputs: Mapping[str, str] | None = None,
                 locals: bool = False, bounds: Mapping[str, float] | None = None):
        self.name = name
        self.fmu = fmu
        self.inputs = dict(inputs) if inputs is not None else signals(fmu, ("input",))
        self.outputs = dict(outputs) if outputs is not None else signals(
            fmu, ("output", "local") if locals else ("output",))
        self.defaults = {s: _start(fmu.variables[s]) for s in self.inputs}
        self.bounds = list((bounds or {}).items())
        fmu.reset()
        fmu.initialize(start_time, dict(parameters or {}))
        self._real_in = [s for s in self.inputs if KINDS.get(fmu.variables[s].type) == "Real"]
        self._real_out = [s for s in self.outputs if KINDS.get(fmu.variables[s].type) == "Real"]
        self._other_in = [s for s in self.inputs if s not in self._real_in]
        self._other_out = [s for s in self.outputs if s not in self._real_out]
        self._io = fmu.step_io(self._real_in, self._real_out)
        self._other = fmu.reader(self._other_out)

    def read(self, t: float) -> dict[str, Any]:
        values = dict(zip(self._real_out, self._io.read()))
        if self._other_out:  # integers, booleans as 0 or 1, strings
            values.update(zip(self._other_out, self._other.read()))
        for signal, bound in self.bounds:
            if not abs(values[signal]) <= bound:  # NaN fails too
                unit = self.outputs[signal]
                raise BoundError(f"signal {signal} = {values[signal]:g} {unit} is beyond the bound of {bound:g} {unit}: "
                                 "the system diverged")
        return values

    def advance(self, t: float, h: float, inputs: Mapping[str, Any]) -> None:
        for signal in self._other_in:
            self.fmu.set(signal, inputs[signal])
        self._io.advance([inputs[signal] for signal in self._real_in], t, h)


class SampledFmu:
    """A co-simulation FMU of a discrete-time controller as a sampled block of the master: its
    doStep(t_k, h) computes its outputs at t_k from the inputs set at t_k (as the exported
    controller FMUs do), so that step(k, t, inputs) sets the inputs, steps the FMU from t_k by
    its sampling period and reads the outputs. The master then schedules it as any sampled
    block (under gauss-seidel its outputs at t_k feed a simulator stepping from t_k; under
    jacobi they reach it one step later), and times its step."""

    def __init__(self, block: FmuBlock, step_s: float):
        self.block, self.step_s = block, step_s
        self.name, self.inputs, self.outputs, self.defaults = block.name, block.inputs, block.outputs, block.defaults

    def step(self, k: int, t: float, inputs: Mapping[str, Any]) -> dict[str, Any]:
        self.block.advance(t, self.step_s, inputs)
        return self.block.read(t + self.step_s)


def _start(variable):
    """An input's start value as a number (FMI requires inputs to have one; 0 if it has none)."""
    kind = KINDS.get(variable.type)
    if kind == "String":
        return variable.start or ""
    if variable.start is None:
        return 0.0 if kind == "Real" else 0
    if kind == "Real":
        return float(variable.start)
    if kind == "Boolean":
        return str(variable.start).lower() in ("true", "1")
    return int(variable.start)
