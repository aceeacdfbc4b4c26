"""The C controllers through ctypes: NativeControllers(scenario) steps the C sensor, planner
and tracker of a scenario and gives, at each step, records shaped like those of
cosim.loop.blocks.ControllerChain (block name -> {signal: value}, the same signals, the mode
as its name, n_detected as a float), so that the two compare field by field; and its state
saved, restored and carried to another process as bytes.
"""

from __future__ import annotations

import ctypes
import functools
import re
from ctypes import POINTER, Structure, byref, c_double, c_int32, c_int64, c_size_t, c_void_p
from pathlib import Path

from controllers import heol, mfpc, pure_pursuit
from cosim.errors import ScenarioError
from cosim.native import settings
from cosim.native.build import cached_library

MESSAGE_LENGTH = 256  # CONTROLLERS_MESSAGE_LENGTH


class Simulation(Structure):
    _fields_ = [("step_s", c_double)]


class Reference(Structure):
    _fields_ = [("kind", c_int32), ("speed_m_per_s", c_double), ("amplitude_m", c_double), ("period_s", c_double),
                ("y_m", c_double), ("height_m", c_double), ("duration_s", c_double)]


class Controller(Structure):
    _fields_ = [("kind", c_int32)] + [(name, c_double) for name in (
        "gain_x_per_s", "gain_y_per_s", "window_s", "alpha_x", "alpha_y", "horizon_s", "weight_q", "weight_r",
        "u2_limit_rad", "u1_min_m_per_s", "lookahead_s")]


class Avoidance(Structure):
    _fields_ = [("sensing_range_m", c_double), ("margin_m", c_double), ("lead_m", c_double)]


class Synchronisation(Structure):
    _fields_ = [("enabled", c_int32), ("threshold_m", c_double), ("window_s", c_double)]


class Vertex(Structure):
    _fields_ = [("x", c_double), ("y", c_double)]


class Obstacle(Structure):
    _fields_ = [("kind", c_int32), ("center_x", c_double), ("center_y", c_double), ("radius", c_double),
                ("vertex_count", c_int32), ("vertex", Vertex * settings.MAX_VERTICES)]


class Config(Structure):
    """ControllersConfig."""

    _fields_ = [("simulation", Simulation), ("reference", Reference), ("controller", Controller),
                ("avoidance", Avoidance), ("synchronisation", Synchronisation), ("obstacle_count", c_int32),
                ("obstacle", Obstacle * settings.MAX_OBSTACLES)]


class Outputs(Structure):
    """ControllersOutputs."""

    _fields_ = [("n_detected", c_int32), ("detected", c_void_p), ("detected_length", c_size_t),
                ("x_ref", c_double), ("y_ref", c_double), ("vx_ref", c_double), ("vy_ref", c_double),
                ("u1_ref", c_double), ("u2_ref", c_double), ("tau", c_double), ("mode", c_int32),
                ("obstacle", c_double), ("path", c_void_p), ("path_length", c_size_t),
                ("u1", c_double), ("u2", c_double), ("Fhat_x", c_double), ("Fhat_y", c_double)]


@functools.cache
def load(path: str | None = None) -> ctypes.CDLL:
    """The library (built into the cache when missing), its functions typed."""
    lib = ctypes.CDLL(str(path or cached_library()))
    message = ctypes.c_char_p
    signatures = {
        "controllers_config_defaults": (None, [POINTER(Config)]),
        "controllers_config_check": (ctypes.c_int, [POINTER(Config), message]),
        "controllers_memory_size": (c_size_t, [POINTER(Config)]),
        "controllers_init": (c_void_p, [c_void_p, c_size_t, POINTER(Config), message]),
        "controllers_step": (ctypes.c_int, [c_void_p, c_int64, c_double, c_double, POINTER(Outputs), message]),
        "controllers_state_size": (c_size_t, [c_void_p]),
        "controllers_save": (ctypes.c_int, [c_void_p, c_void_p, c_size_t, message]),
        "controllers_restore": (ctypes.c_int, [c_void_p, c_void_p, c_size_t, message]),
        "controllers_state_config": (ctypes.c_int, [c_void_p, c_size_t, POINTER(Config), message]),
        "controllers_config_size": (c_size_t, []),
        "controllers_outputs_size": (c_size_t, []),
    }
    for name, (restype, argtypes) in signatures.items():
        function = getattr(lib, name)
        function.restype, function.argtypes = restype, argtypes
    if lib.controllers_config_size() != ctypes.sizeof(Config) or lib.controllers_outputs_size() != ctypes.sizeof(Outputs):
        raise RuntimeError(f"{path}: its ControllersConfig or ControllersOutputs differs from cosim/native/binding.py's")
    return lib


_PATH = re.compile(r"(\w+)(?:\[(\d+)\])?")


def assign(config: Config, field: str, value) -> None:
    """Set a field of the config by its path (`controller.window_s`, `obstacle[2].vertex[0].x`)."""
    target = config
    parts = field.split(".")
    for part in parts[:-1]:
        name, index = _PATH.fullmatch(part).groups()
        target = getattr(target, name)
        if index is not None:
            target = target[int(index)]
    setattr(target, parts[-1], value)


def read(config: Config, field: str):
    """A field of the config by its path (assign's inverse)."""
    target = config
    for part in field.split("."):
        name, index = _PATH.fullmatch(part).groups()
        target = getattr(target, name)
        if index is not None:
            target = target[int(index)]
    return target


def defaults(lib=None) -> Config:
    """The C defaults (cosim/loop/scenario.py's)."""
    lib = lib or load()
    config = Config()
    lib.controllers_config_defaults(byref(config))
    return config


def config_of(scenario, lib=None) -> Config:
    """The scenario's config: the C defaults, then every setting the scenario gives."""
    lib = lib or load()
    config = defaults(lib)
    for name, value in settings.values(scenario).items():
        assign(config, settings.BY_NAME[name].field, value)
    return config


def check(config: Config, lib=None) -> None:
    """ScenarioError with the C model's one line when it refuses the config."""
    lib = lib or load()
    message = ctypes.create_string_buffer(MESSAGE_LENGTH)
    if lib.controllers_config_check(byref(config), message):
        raise ScenarioError(message.value.decode())


def _aligned(size: int):
    return (ctypes.c_uint64 * ((size + 7) // 8))()


TRACKERS = {0: heol, 1: mfpc, 2: pure_pursuit}


class NativeControllers:
    """The scenario's sensor, planner and tracker in C, stepped as ControllerChain steps the
    Python blocks: step(k, x_meas, y_meas) at t_k = k step_s."""

    def __init__(self, scenario=None, library: str | Path | None = None, config: Config | None = None):
        self._lib = load(str(library) if library else None)
        self.config = config if config is not None else config_of(scenario, self._lib)
        check(self.config, self._lib)
        self._message = ctypes.create_string_buffer(MESSAGE_LENGTH)
        size = self._lib.controllers_memory_size(byref(self.config))
        self._memory = _aligned(size)
        self._handle = self._lib.controllers_init(self._memory, size, byref(self.config), self._message)
        if not self._handle:
            raise ScenarioError(self._message.value.decode())
        self._outputs = Outputs()
        tracker = TRACKERS[self.config.controller.kind]
        self._tracker_inputs = tuple(tracker.INPUTS)
        self._tracker_outputs = tuple(tracker.OUTPUTS)

    @property
    def memory_size(self) -> int:
        return ctypes.sizeof(self._memory)

    def step_outputs(self, k: int, x_meas: float, y_meas: float) -> Outputs:
        """One step; the C outputs as they are (strings as pointers: see step)."""
        if self._lib.controllers_step(self._handle, k, x_meas, y_meas, byref(self._outputs), self._message):
            raise RuntimeError(f"step {k}: {self._message.value.decode()}")
        return self._outputs

    def step(self, k: int, x_meas: float, y_meas: float) -> dict[str, dict]:
        """Every block's record (inputs and outputs) at step k, as ControllerChain.step gives it."""
        o = self.step_outputs(k, x_meas, y_meas)
        detected = ctypes.string_at(o.detected, o.detected_length).decode()
        path = ctypes.string_at(o.path, o.path_length).decode()
        plan = {"x_ref": o.x_ref, "y_ref": o.y_ref, "vx_ref": o.vx_ref, "vy_ref": o.vy_ref, "u1_ref": o.u1_ref,
                "u2_ref": o.u2_ref, "tau": o.tau, "mode": settings.MODES[o.mode], "obstacle": o.obstacle,
                "path": path}
        position = {"x_meas": x_meas, "y_meas": y_meas}
        command = {"u1": o.u1, "u2": o.u2, "Fhat_x": o.Fhat_x, "Fhat_y": o.Fhat_y}
        known = {**position, **plan}
        return {"plant": dict(position),
                "sensor": {**position, "n_detected": float(o.n_detected), "detected": detected},
                "planner": {**position, "detected": detected, **plan},
                "controller": {**{name: known[name] for name in self._tracker_inputs},
                               **{name: command[name] for name in self._tracker_outputs}}}

    # -- state ------------------------------------------------------------------------------

    def save(self) -> bytes:
        """The state, as bytes (the same in memory and on disk: it holds no pointer)."""
        size = self._lib.controllers_state_size(self._handle)
        buffer = _aligned(size)
        if self._lib.controllers_save(self._handle, buffer, size, self._message):
            raise RuntimeError(self._message.value.decode())
        return ctypes.string_at(buffer, size)

    def restore(self, state: bytes) -> None:
        """Back to a saved state (ValueError with the C model's message when it is refused)."""
        buffer = _aligned(len(state))
        ctypes.memmove(buffer, state, len(state))
        if self._lib.controllers_restore(self._handle, buffer, len(state), self._message):
            raise ValueError(self._message.value.decode())

    @classmethod
    def from_state(cls, state: bytes, library: str | Path | None = None) -> "NativeControllers":
        """A fresh instance, of the state's own config, at that state (another process may have
        saved it)."""
        lib = load(str(library) if library else None)
        buffer = _aligned(len(state))
        ctypes.memmove(buffer, state, len(state))
        config, message = Config(), ctypes.create_string_buffer(MESSAGE_LENGTH)
        if lib.controllers_state_config(buffer, len(state), byref(config), message):
            raise ValueError(message.value.decode())
        controllers = cls(library=library, config=config)
        controllers.restore(state)
        return controllers
