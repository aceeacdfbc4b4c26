"""The controller FMU's FMI 3.0 slave, for pythonfmu3 (cosim/export/slave.py does the work).
Built into the FMU by cosim.export.controller_fmu; pythonfmu3's binary runs it in the host's Python."""

from pythonfmu3 import Boolean, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, Float64, Int32
from pythonfmu3.fmi3slave import Fmi3StepResult

from cosim.export.slave import CoreSlave


class DubinsController(CoreSlave, Fmi3Slave):
    TYPES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean}
    CAUSALITY = {"input": Fmi3Causality.input, "output": Fmi3Causality.output, "parameter": Fmi3Causality.parameter}
    VARIABILITY = {"input": Fmi3Variability.continuous, "output": Fmi3Variability.discrete,
                   "parameter": Fmi3Variability.fixed}
    ERROR = Fmi3Status.error
    FAILED_STEP = Fmi3StepResult(status=Fmi3Status.error)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0  # FMI 3.0 asks for an independent variable
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, description="Simulation time",
                                       unit="s"))
        self.register_core()

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        return super().do_step(current_time, step_size)
