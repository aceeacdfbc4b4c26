"""One co-simulation FMU instance through fmpy, with the same calls for FMI 2.0 and FMI 3.0.

Every failed FMI call raises FmuError with the FMI function's name and the message the FMU
logged for it.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from pathlib import Path

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave

from cosim.errors import FmuError

_STATUS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")
ERROR_CATEGORIES = ("logStatusDiscard", "logStatusError", "logStatusFatal")  # the standard names
# the scalar types exchanged, FMI 2.0 and 3.0 names -> one kind
KINDS = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer", "Enumeration": "Integer",
         "Boolean": "Boolean", "String": "String"}
# a kind -> fmpy's name for it in get/set calls, by FMI version
CALL_NAMES = {2: {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String"},
              3: {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}}


class Fmu:
    """An instantiated FMU. Use as a context manager, or call free()."""

    def __init__(self, path: str | Path, instance_name: str = "plant", validate: bool = True, model_description=None,
                 unzip_parent: Path | None = None):
        """validate: check the model description against the FMI schema (fmpy's check);
        model_description: the file's, as fmpy has already read it (then it is not read again);
        unzip_parent: the folder to extract the FMU into (a new folder in it; default: the
        system's temporary folder). free() removes what was extracted."""
        self.path = Path(path)
        self.model_description = model_description or read_model_description(str(self.path), validate=validate)
        self.fmi_version = int(self.model_description.fmiVersion.split(".")[0])
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.messages: list[str] = []
        self._unzipdir = extract(str(self.path), include=lambda name: name.startswith(("binaries/", "resources/")),
                                 unzipdir=None if unzip_parent is None else tempfile.mkdtemp(dir=unzip_parent))
        kwargs = dict(
            guid=self.model_description.guid,
            unzipDirectory=self._unzipdir,
            modelIdentifier=self.model_description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        try:
            if self.fmi_version == 2:
                self.raw = FMU2Slave(**kwargs)
                self._callbacks = _fmi2_callbacks(self._log)
                self._call(self.raw.instantiate, callbacks=self._callbacks)
            else:
                self.raw = FMU3Slave(**kwargs)
                self._call(self.raw.instantiate, logMessage=self._log_fmi3)
            errors = [c.name for c in self.model_description.logCategories if c.name in ERROR_CATEGORIES]
            if errors:  # so that a failed call comes with the FMU's reason (some log nothing otherwise)
                self._call(self.raw.setDebugLogging, True, errors)
        except BaseException:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            raise

    # -- logging -------------------------------------------------------------------------

    def _log(self, environment, instance_name, status, category, message) -> None:
        self.messages.append(f"[{_STATUS[status] if 0 <= status < 6 else status}] {message.decode()}")

    def _log_fmi3(self, environment, status, category, message) -> None:
        self._log(environment, None, status, category, message)

    def _call(self, function, *args, **kwargs):
        before = len(self.messages)
        try:
            return function(*args, **kwargs)
        except FMICallException as error:
            logged = "; ".join(self.messages[before:]) or "no message logged"
            raise FmuError(f"{error.function} failed: {logged}", error.status) from None
        except Exception as error:
            if before == len(self.messages):
                raise
            raise FmuError(f"{error}: {'; '.join(self.messages[before:])}") from None

    # -- life cycle ----------------------------------------------------------------------

    def initialize(self, start_time: float = 0.0, parameters: dict | None = None) -> None:
        """Enter initialization, set the parameters by name, exit initialization."""
        if self.fmi_version == 2:
            self._call(self.raw.setupExperiment, startTime=start_time)
            self._call(self.raw.enterInitializationMode)
        else:
            self._call(self.raw.enterInitializationMode, startTime=start_time)
        for name, value in (parameters or {}).items():
            self.set(name, value)
        self._call(self.raw.exitInitializationMode)

    def do_step(self, current_time: float, step_size: float) -> None:
        self._call(self.raw.doStep, currentCommunicationPoint=current_time, communicationStepSize=step_size)

    def reset(self) -> None:
        self._call(self.raw.reset)

    def terminate(self) -> None:
        self._call(self.raw.terminate)

    def free(self) -> None:
        if self._unzipdir is not None:
            try:
                self.raw.freeInstance()
            finally:
                shutil.rmtree(self._unzipdir, ignore_errors=True)
                self._unzipdir = None

    def __enter__(self) -> Fmu:
        return self

    def __exit__(self, *exc) -> None:
        self.free()

    # -- variables -----------------------------------------------------------------------

    def value_references(self, names) -> list[int]:
        try:
            return [self.variables[name].valueReference for name in names]
        except KeyError as error:
            raise FmuError(f"{self.path.name} has no variable {error.args[0]!r}") from None

    def set_real(self, vrs: list[int], values) -> None:
        setter = self.raw.setReal if self.fmi_version == 2 else self.raw.setFloat64
        self._call(setter, vrs, list(values))

    def get_real(self, vrs: list[int]) -> list[float]:
        getter = self.raw.getReal if self.fmi_version == 2 else self.raw.getFloat64
        return self._call(getter, vrs)

    def _typed(self, name: str, verb: str):
        """fmpy's get or set function for the variable's type (Real, Integer, Boolean, String)."""
        kind = KINDS.get(self.variables[name].type)
        if kind is None:
            raise FmuError(f"{self.path.name}: variable {name} is of type {self.variables[name].type}, "
                           "which cannot be read or set here")
        return getattr(self.raw, f"{verb}{CALL_NAMES[self.fmi_version][kind]}")

    def set(self, name: str, value) -> None:
        (vr,) = self.value_references([name])
        self._call(self._typed(name, "set"), [vr], [value.encode() if isinstance(value, str) else value])

    def get(self, name: str):
        """The variable's value; a String as str (fmpy gives its bytes)."""
        (vr,) = self.value_references([name])
        value = self._call(self._typed(name, "get"), [vr])[0]
        return value.decode() if isinstance(value, bytes) else value

    def step_io(self, input_names, output_names) -> StepIO:
        """Fast, preallocated read/set/step calls for a master's loop."""
        return StepIO(self, list(input_names), list(output_names))

    def reader(self, names) -> TypedReader:
        """Fast, preallocated reads of integer, boolean and string variables for a master's loop."""
        return TypedReader(self, list(names))

    # -- FMU state -----------------------------------------------------------------------

    def get_state(self):
        return self._call(self.raw.getFMUstate if self.fmi_version == 2 else self.raw.getFMUState)

    def set_state(self, state) -> None:
        self._call(self.raw.setFMUstate if self.fmi_version == 2 else self.raw.setFMUState, state)

    def free_state(self, state) -> None:
        self._call(self.raw.freeFMUstate if self.fmi_version == 2 else self.raw.freeFMUState, state)

    def serialize_state(self, state) -> bytes:
        serialize = self.raw.serializeFMUstate if self.fmi_version == 2 else self.raw.serializeFMUState
        return bytes(self._call(serialize, state))

    def deserialize_state(self, data: bytes):
        deserialize = self.raw.deSerializeFMUstate if self.fmi_version == 2 else self.raw.deserializeFMUState
        return self._call(deserialize, data)


class StepIO:
    """Preallocated direct calls for the hot loop of a master: read the outputs, then set the
    inputs and step. Checks every status like the rest of Fmu."""

    def __init__(self, fmu: Fmu, input_names, output_names):
        self.fmu = fmu
        prefix = f"fmi{fmu.fmi_version}"
        real = "Real" if fmu.fmi_version == 2 else "Float64"
        dll = fmu.raw.dll
        vr, double = ctypes.c_uint32, ctypes.c_double
        self._component = ctypes.c_void_p(fmu.raw.component)
        self._n_in, self._n_out = len(input_names), len(output_names)
        self._in_vr = (vr * self._n_in)(*fmu.value_references(input_names))
        self._out_vr = (vr * self._n_out)(*fmu.value_references(output_names))
        self._in = (double * self._n_in)()
        self._out = (double * self._n_out)()
        array_args = [ctypes.c_void_p, ctypes.POINTER(vr), ctypes.c_size_t, ctypes.POINTER(double)]
        if fmu.fmi_version == 3:
            array_args.append(ctypes.c_size_t)  # nValues
        self._get, self._set, self._step = (dll[f"{prefix}Get{real}"], dll[f"{prefix}Set{real}"], dll[f"{prefix}DoStep"])
        for function in (self._get, self._set, self._step):
            function.restype = ctypes.c_int
        self._get.argtypes = self._set.argtypes = array_args
        # the arguments of each call, built once
        self._get_args = (self._component, self._out_vr, self._n_out, self._out)
        self._set_args = (self._component, self._in_vr, self._n_in, self._in)
        if fmu.fmi_version == 2:
            self._step.argtypes = [ctypes.c_void_p, double, double, ctypes.c_int]
            self._step_tail = (1,)
        else:
            self._step.argtypes = [ctypes.c_void_p, double, double, ctypes.c_bool] + [ctypes.c_void_p] * 4
            self._flags = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()]
            self._step_tail = (True, *map(ctypes.byref, self._flags))
            self._get_args += (self._n_out,)  # nValues
            self._set_args += (self._n_in,)

    def _failed(self, status: int, function: str) -> FmuError:
        logged = "; ".join(self.fmu.messages[-1:]) or "no message logged"
        return FmuError(f"fmi{self.fmu.fmi_version}{function} failed: {logged}", status)

    def read(self) -> list[float]:
        status = self._get(*self._get_args)
        if status > 1:
            raise self._failed(status, "Get")
        return self._out[:]

    def advance(self, values, t: float, h: float) -> None:
        """Set the inputs to `values` (in the order given to step_io) and step from t by h."""
        self._in[:] = values
        status = self._set(*self._set_args)
        if status > 1:
            raise self._failed(status, "Set")
        status = self._step(self._component, t, h, *self._step_tail)
        if status > 1:
            raise self._failed(status, "DoStep")


# the direct getters of TypedReader: FMI version -> variable type -> (function suffix, C value type)
_DIRECT = {2: {"Integer": ("Integer", ctypes.c_int32), "Boolean": ("Boolean", ctypes.c_int),
               "String": ("String", ctypes.c_char_p)},
           3: {"Int32": ("Int32", ctypes.c_int32), "Boolean": ("Boolean", ctypes.c_bool),
               "String": ("String", ctypes.c_char_p)}}


class TypedReader:
    """Preallocated direct calls that read integer, boolean and string variables, one call per
    type, for the hot loop of a master (fmpy's typed calls cost tens of microseconds each).
    read() gives the values in the order of the names: integers and booleans as int, strings as
    str. A variable of another type (an FMI 3.0 enumeration) is read through Fmu.get."""

    def __init__(self, fmu: Fmu, names):
        self.fmu, self.names = fmu, names
        direct = _DIRECT[fmu.fmi_version]
        dll, vr = fmu.raw.dll, ctypes.c_uint32
        self._component = ctypes.c_void_p(fmu.raw.component)
        self._calls, self._slow = [], []
        for type_name, (suffix, value_type) in direct.items():
            places = [i for i, name in enumerate(names) if fmu.variables[name].type == type_name]
            if not places:
                continue
            n = len(places)
            vrs = (vr * n)(*fmu.value_references([names[i] for i in places]))
            values = (value_type * n)()
            function = dll[f"fmi{fmu.fmi_version}Get{suffix}"]
            function.restype = ctypes.c_int
            args = (self._component, vrs, n, values) + ((n,) if fmu.fmi_version == 3 else ())
            self._calls.append((function, args, values, places, suffix))
        covered = {i for _, _, _, places, _ in self._calls for i in places}
        self._slow = [(i, name) for i, name in enumerate(names) if i not in covered]

    def read(self) -> list:
        found = [None] * len(self.names)
        for function, args, values, places, suffix in self._calls:
            status = function(*args)
            if status > 1:
                logged = "; ".join(self.fmu.messages[-1:]) or "no message logged"
                raise FmuError(f"fmi{self.fmu.fmi_version}Get{suffix} failed: {logged}", status)
            for i, value in zip(places, values):
                found[i] = value.decode() if suffix == "String" else int(value)
        for i, name in self._slow:
            value = self.fmu.get(name)
            found[i] = value if isinstance(value, str) else int(value)
        return found


def _fmi2_callbacks(log) -> fmi2CallbackFunctions:
    """FMI 2 callbacks with fmpy's native proxy, which formats the variadic message."""
    from fmpy.logging import addLoggerProxy

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(ctypes.byref(callbacks))
    return callbacks
