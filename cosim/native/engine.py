"""The native engine of campaigns: a scenario's closed loop compiled (closed_loop.c: the plant's
model and the C controllers, stepped with the master's schedule), run through ctypes, its
signals returned as the Log that the master's recorder would give for the same run (the
/plant and /planner signals that the metrics read), so that cosim.analysis.metrics computes
the same metrics from either.

It applies to the bundled plant and the C controllers' trackers (HEOL, MFPC, pure pursuit);
where it does not, `not_native` says why and the master runs the scenario.
"""

from __future__ import annotations

import ctypes
from ctypes import POINTER, Structure, byref, c_double, c_int32, c_int64, c_size_t, c_void_p

import numpy as np

from cosim.log.recorder import Log
from cosim.native import binding, settings

POSITION_BOUND_M = 1e6  # cosim/loop/blocks.py's: a car farther than this has diverged
SCHEDULES = {"gauss-seidel": 0, "jacobi": 1}


class NativeRunError(RuntimeError):
    """A run of the native engine stopped (a refused parameter, a diverging loop); the message
    says why, as the master's would."""


class ClosedLoopRun(Structure):
    _fields_ = [("x0", c_double), ("y0", c_double), ("p_amplitude", c_double), ("p_hold", c_double),
                ("p_seed", c_int32), ("noise_std", c_double), ("noise_seed", c_int32), ("step_s", c_double),
                ("n_steps", c_int64), ("schedule", c_int32), ("position_bound_m", c_double)]


class ClosedLoopSignals(Structure):
    _fields_ = [(name, POINTER(c_double)) for name in ("x", "y", "u1", "u2", "x_ref", "y_ref", "tau")] + \
               [("mode", POINTER(c_int32))]


def not_native(scenario, fmu_given: bool) -> str | None:
    """Why the native engine cannot run this scenario (None: it can)."""
    kind = getattr(scenario.controller, "kind", "")
    if kind not in settings.CONTROLLER_KINDS:
        return f"the native engine has no {kind} controller (it has {', '.join(settings.CONTROLLER_KINDS)})"
    if fmu_given:
        return "the native engine runs the bundled plant's model, not another FMU (--fmu)"
    return None


def _library():
    lib = binding.load()
    if not getattr(lib, "_closed_loop_typed", False):
        lib.closed_loop_run.restype = c_int64
        lib.closed_loop_run.argtypes = [POINTER(ClosedLoopRun), POINTER(binding.Config), c_void_p, c_size_t,
                                        POINTER(ClosedLoopSignals), ctypes.c_char_p]
        for name in ("closed_loop_run_size", "closed_loop_signals_size"):
            getattr(lib, name).restype, getattr(lib, name).argtypes = c_size_t, []
        if (lib.closed_loop_run_size() != ctypes.sizeof(ClosedLoopRun)
                or lib.closed_loop_signals_size() != ctypes.sizeof(ClosedLoopSignals)):
            raise RuntimeError("closed_loop.h's structures differ from cosim/native/engine.py's")
        lib._closed_loop_typed = True
    return lib


MODE_NAMES = np.array(settings.MODES)
_buffers: dict[int, ctypes.Array] = {}  # this process's memory for the controllers, by size, reused run after run


def _memory(size: int) -> ctypes.Array:
    """8-byte aligned memory of at least `size` bytes (controllers_init initialises what it uses)."""
    words = (size + 7) // 8
    if words not in _buffers:
        _buffers.clear()
        _buffers[words] = (ctypes.c_uint64 * words)()
    return _buffers[words]


def _run_settings(scenario, parameters: dict) -> ClosedLoopRun:
    simulation = scenario.simulation
    return ClosedLoopRun(**parameters, step_s=simulation.step_s, n_steps=scenario.n_steps,
                         schedule=SCHEDULES[simulation.schedule], position_bound_m=POSITION_BOUND_M)


def record(scenario, parameters: dict) -> Log:
    """Run the scenario's closed loop in C: its Log (/plant t, x, y, u1, u2; /planner t, x_ref,
    y_ref, tau, mode; the scenario record given by the caller is not needed by the metrics).
    parameters: the plant's (cosim.loop.blocks.plant_parameters). NativeRunError if it stops."""
    lib = _library()
    config = binding.config_of(scenario, lib)
    binding.check(config, lib)
    steps = scenario.n_steps + 1
    columns = {name: np.empty(steps) for name in ("x", "y", "u1", "u2", "x_ref", "y_ref", "tau")}
    mode = np.empty(steps, dtype=np.int32)
    signals = ClosedLoopSignals(**{name: column.ctypes.data_as(POINTER(c_double)) for name, column in columns.items()},
                                mode=mode.ctypes.data_as(POINTER(c_int32)))
    size = lib.controllers_memory_size(byref(config))
    memory = _memory(size)
    message = ctypes.create_string_buffer(binding.MESSAGE_LENGTH)
    recorded = lib.closed_loop_run(byref(_run_settings(scenario, parameters)), byref(config), memory, size,
                                   byref(signals), message)
    if recorded != steps:
        raise NativeRunError(f"t = {recorded * scenario.simulation.step_s:.2f} s: {message.value.decode()}")
    t = np.arange(steps) * scenario.simulation.step_s
    names = MODE_NAMES[mode]  # an array of strings (the metrics take it as they take a list)
    log = Log()
    log.signals["/plant"] = {"t": t, "x": columns["x"], "y": columns["y"], "u1": columns["u1"], "u2": columns["u2"]}
    log.signals["/planner"] = {"t": t, "x_ref": columns["x_ref"], "y_ref": columns["y_ref"], "tau": columns["tau"],
                               "mode": names}
    return log
