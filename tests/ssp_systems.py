"""SSP systems built by the tests: a user's own plant FMU (a pythonfmu class of the same car with
a turn-rate limit), archives written from a SystemStructure, and archives edited to be wrong."""

from __future__ import annotations

import shutil
import sys
import textwrap
import zipfile
from pathlib import Path

from cosim.ssp.ssd import Component, Connector, Link, Parameter, SystemStructure, write_ssp

TURN_LIMITED_CAR = textwrap.dedent('''
    import math

    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


    class TurnLimitedCar(Fmi2Slave):
        """A Dubins car whose heading follows the commanded one at a bounded turn rate."""

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.u1 = self.u2 = 0.0
            self.x0, self.y0, self.max_turn_rate = 0.0, 0.0, 3.0
            self.x_meas = self.y_meas = self.heading = 0.0
            for name in ("u1", "u2"):
                self.register_variable(Real(name, causality=Fmi2Causality.input))
            for name in ("x_meas", "y_meas"):
                self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
            self.register_variable(Real("heading", causality=Fmi2Causality.local, variability=Fmi2Variability.discrete))
            for name in ("x0", "y0", "max_turn_rate"):
                self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))

        def exit_initialization_mode(self):
            self.x_meas, self.y_meas = self.x0, self.y0

        def do_step(self, current_time, step_size):
            limit = self.max_turn_rate * step_size
            self.heading += max(-limit, min(limit, self.u2 - self.heading))
            self.x_meas += step_size * self.u1 * math.cos(self.heading)
            self.y_meas += step_size * self.u1 * math.sin(self.heading)
            return True
''')


def build_turn_limited_car(folder: Path) -> Path:
    """The user's plant FMU (FMI 2.0, pythonfmu), built into folder."""
    from pythonfmu.builder import FmuBuilder

    script = folder / "turn_limited_car.py"
    script.write_text(TURN_LIMITED_CAR)
    try:
        return Path(FmuBuilder.build_FMU(script, dest=folder))
    finally:
        sys.modules.pop("turn_limited_car", None)
        while str(folder) in sys.path:
            sys.path.remove(str(folder))


def car_and_controller(path: Path, car: Path, controller: Path, start=(0.0, 0.0), stop_time_s: float = 20.0) -> Path:
    """An SSP of our controller FMU driving the user's car."""
    system = SystemStructure(
        name="car_and_controller",
        components=[Component("controller", "resources/controller.fmu"),
                    Component("car", "resources/car.fmu", [Connector("u1", "input"), Connector("x_meas", "output")],
                              [Parameter("x0", "Real", repr(start[0])), Parameter("y0", "Real", repr(start[1])),
                               Parameter("max_turn_rate", "Real", "3.0")])],
        connections=[Link("car", "x_meas", "controller", "x_meas"), Link("car", "y_meas", "controller", "y_meas"),
                     Link("controller", "u1", "car", "u1"), Link("controller", "u2", "car", "u2")],
        stop_time_s=stop_time_s, step_s=0.01)
    return write_ssp(path, system, {"resources/controller.fmu": controller, "resources/car.fmu": car})


def edited(source: Path, target: Path, ssd=None, drop=(), replace=None) -> Path:
    """A copy of an SSP archive with its SystemStructure.ssd passed through `ssd` (text -> text),
    the members in `drop` left out and `replace` {member: bytes or a function of the bytes}."""
    replace = replace or {}
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            if name in drop:
                continue
            data = old.read(name)
            if name == "SystemStructure.ssd" and ssd is not None:
                data = ssd(data.decode()).encode()
            if name in replace:
                data = replace[name](data) if callable(replace[name]) else replace[name]
            new.writestr(name, data)
        for name, data in replace.items():
            if name not in old.namelist():
                new.writestr(name, data)
    return target


def fmu_with_model_description(source: Path, target: Path, edit) -> Path:
    """A copy of an FMU whose modelDescription.xml is passed through `edit` (text -> text)."""
    shutil.copyfile(source, target)
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            data = old.read(name)
            new.writestr(name, edit(data.decode()).encode() if name == "modelDescription.xml" else data)
    return target
