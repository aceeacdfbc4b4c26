"""The controller FMU's FMI 2.0 slave, for pythonfmu (cosim/export/slave.py does the work).
Built into the FMU by cosim.export.controller_fmu; pythonfmu's binary runs it in the host's Python."""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from cosim.export.slave import CoreSlave


class DubinsController(CoreSlave, Fmi2Slave):
    TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
    CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output, "parameter": Fmi2Causality.parameter}
    VARIABILITY = {"input": Fmi2Variability.continuous, "output": Fmi2Variability.discrete,
                   "parameter": Fmi2Variability.fixed}
    ERROR = Fmi2Status.error
    FAILED_STEP = False  # pythonfmu 0.7 reports it as fmi2Discard

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.register_core()
