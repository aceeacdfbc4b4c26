"""A scenario made into an execution: the plant FMU, the planner and the tracker, connected,
observed by the MCAP logger; and one run of it."""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import fmpy
import foxglove
import numpy as np

from controllers.heol import HeolTracker
from controllers.mfpc import MfpcTracker
from controllers.nmpc import Nmpc
from controllers.pure_pursuit import PurePursuit
from controllers.planner import Planner
from controllers.sensor import ObstacleSensor
from cosim.errors import UsageError, require
from cosim.fmu import Fmu
from cosim.master import Connection, Execution
from cosim.mcap_log import McapLogger
from cosim.plant import PlantBlock
from cosim.recorder import Log, SignalRecorder
from cosim.scene import Scene
from cosim.scenario import Heol, Mfpc, Scenario, to_record
from cosim.scenario import PurePursuit as PurePursuitSettings
from fmu_plant.build import cached_fmu, project_version

def connections(tracker) -> list[str]:
    """plant -> sensor -> planner -> tracker -> plant; the tracker takes what it declares."""
    lines = [f"plant.{signal} -> {block}.{signal}" for block in ("sensor", "planner") for signal in ("x_meas", "y_meas")]
    lines.append("sensor.detected -> planner.detected")
    for signal in tracker.inputs:
        source = "plant" if signal in PlantBlock.outputs else "sensor" if signal in ObstacleSensor.outputs else "planner"
        lines.append(f"{source}.{signal} -> {tracker.name}.{signal}")
    lines += [f"{tracker.name}.u1 -> plant.u1", f"{tracker.name}.u2 -> plant.u2"]
    return lines


def plant_parameters(scenario: Scenario) -> dict:
    x0, y0 = scenario.start_position()
    return {"x0": x0, "y0": y0, "p_amplitude": scenario.disturbance.amplitude, "p_hold": scenario.disturbance.hold_s,
            "p_seed": scenario.disturbance.seed, "noise_std": scenario.noise.std_m, "noise_seed": scenario.noise.seed}


def controller_blocks(scenario: Scenario) -> list:
    """The sensor, the planner and the tracker of the scenario: pure blocks, fresh state."""
    ts = scenario.simulation.step_s
    c, avoidance, sync = scenario.controller, scenario.avoidance, scenario.synchronisation
    side, heading_limit = "shorter", None
    if isinstance(c, Heol):
        tracker = HeolTracker(c.gain_x_per_s, c.gain_y_per_s, c.window_s, ts)
    elif isinstance(c, Mfpc):
        tracker = MfpcTracker(c.alpha_x, c.alpha_y, c.horizon_s, c.weight_q, c.weight_r, c.window_s,
                              c.u2_limit_rad, ts, c.u1_min_m_per_s)
        side = "right"  # the u2 constraint: MFPC always passes on the right (docs/algorithms.md section 3)
        heading_limit = mfpc_path_heading(c.u2_limit_rad)
    elif isinstance(c, PurePursuitSettings):
        tracker = PurePursuit(c.lookahead_s)
    else:
        require("casadi", "nmpc", "the NMPC baseline (controller kind 'nmpc')")
        tracker = Nmpc(c.horizon_steps, c.stage_s, c.weight_speed, c.weight_turn, c.u1_max_m_per_s,
                       avoidance.margin_m, c.solve_every_steps)
    sensor = ObstacleSensor(scenario.obstacles, avoidance.sensing_range_m)
    planner = Planner(scenario.reference, ts, margin_m=avoidance.margin_m, side=side, lead_m=avoidance.lead_m,
                      sync_enabled=sync.enabled, sync_threshold_m=sync.threshold_m, sync_window_s=sync.window_s,
                      heading_limit_rad=heading_limit)
    return [sensor, planner, tracker]


def mfpc_path_heading(u2_limit_rad: float) -> float:
    """The steepest bypass heading the planner may give MFPC: the heading whose slope is
    PATH_SLOPE_SHARE of the slope MFPC's clamped heading reaches against the paper's worst
    crosswind (p = -0.5 halves the lateral speed: 0.5 tan(u2_limit)); the rest is left to the
    feedback. The planner tries half of that slope first."""
    return math.atan(PATH_SLOPE_SHARE * 0.5 * math.tan(u2_limit_rad))


PATH_SLOPE_SHARE = 0.6  # 0.6 x 0.5 x tan(1.45 rad) = 2.47: 68 degrees (51 for half the slope)


def _read_member(fmu: Path, name: str) -> bytes | None:
    with zipfile.ZipFile(fmu) as archive:
        return archive.read(name) if name in archive.namelist() else None


def log_metadata(scenario: Scenario, fmu: Path, md) -> dict[str, dict[str, str]]:
    """The `scenario` (resolved, one JSON value per table), `versions` and `fmu` records of a log
    (md: the FMU's model description, as fmpy reads it)."""
    build = json.loads(_read_member(fmu, "documentation/build.json") or b"{}")
    versions = {"dubins-cosim": project_version(), "fmpy": fmpy.__version__, "numpy": np.__version__,
                "python": sys.version.split()[0], "fmi": md.fmiVersion,
                "compiler": build.get("compiler", "unknown"), "cmake": build.get("cmake", "unknown")}
    identity = {"file": fmu.name, "sha256": hashlib.sha256(fmu.read_bytes()).hexdigest(),
                "instantiation_token": md.guid, "fmi_version": md.fmiVersion}
    return {"scenario": to_record(scenario), "versions": versions, "fmu": identity}


@dataclass
class RunResult:
    log_path: Path
    log: Log  # the run's signals and metadata as read_log gives them, kept in memory
    controller_ns: np.ndarray  # planner + tracker wall time per step
    loop_s: float  # the stepping loop alone (Execution.run)


class Pacer:
    """Observer that holds the run back to real time (times `speed`), for a live view.

    It sleeps only once the run is `batch_s` ahead of the clock, so steps run in bursts of
    about batch_s / step: a step right after a sleep runs on cold caches, and sleeping before
    every step would make the controllers' timing column measure the wake-up, not the work."""

    def __init__(self, speed: float = 1.0, batch_s: float = 0.1):
        self.speed, self.batch_s = speed, batch_s

    def start(self, execution) -> None:
        self.started = time.monotonic()

    def observe(self, k: int, t: float, signals) -> None:
        ahead = self.started + t / self.speed - time.monotonic()
        if ahead >= self.batch_s:
            time.sleep(ahead)

    def stop(self, error) -> None:
        pass


def system(scenario: Scenario, plant, observers=(), timing: bool = True) -> Execution:
    """The scenario's execution: plant (a simulator block) -> sensor -> planner -> tracker -> plant."""
    controllers = controller_blocks(scenario)
    return Execution([plant, *controllers], [Connection.parse(c) for c in connections(controllers[-1])],
                     step_size=scenario.simulation.step_s, stop_time=scenario.simulation.stop_time_s,
                     observers=list(observers), timing=timing, schedule=scenario.simulation.schedule)


def controller_ns(execution: Execution) -> np.ndarray:
    """The controllers' (sampled blocks') wall time per step, summed over the blocks."""
    return np.sum(list(execution.step_ns.values()), axis=0)


def run(scenario: Scenario, scenario_text: str, log_path: str | Path, fmu: Path | None = None,
        progress=None, live: tuple[str, int] | None = None) -> RunResult:
    """Run the scenario and write its log; a failed run still leaves a finished log with the error.

    live: (host, port) of a Foxglove WebSocket server that streams the same channels as the
    log while the run is paced to real time; None: nothing listens."""
    # our own build is checked by the tests; another FMU is checked against the FMI schema
    own = fmu is None
    fmu = Path(fmu) if fmu is not None else cached_fmu(scenario.simulation.fmi_version, log=progress)
    server = None
    with Fmu(fmu, instance_name="plant", validate=not own) as instance:
        logger = McapLogger(
            log_path, log_metadata(scenario, fmu, instance.model_description),
            attachments=[("scenario.toml", "application/toml", scenario_text.encode()),
                         ("modelDescription.xml", "application/xml", _read_member(fmu, "modelDescription.xml"))],
            extras=[Scene(scenario)],
        )
        recorder = SignalRecorder(logger.metadata)
        execution = system(scenario, PlantBlock(instance, plant_parameters(scenario)),
                           [logger, recorder] if live is None else [logger, recorder, Pacer()])
        if live is not None:
            try:
                server = foxglove.start_server(name="dubins-cosim", host=live[0], port=live[1], context=logger.context)
            except Exception as error:  # foxglove-sdk raises its own errors for a port in use, a bad host
                raise UsageError(f"the live server on {live[0]}:{live[1]} could not start: {error}") from None
            if progress is not None:
                progress(f"live: Foxglove WebSocket server on ws://{live[0]}:{server.port}")
        loop_started = time.perf_counter()
        try:
            execution.run()
        finally:
            if server is not None:
                server.stop()
        loop_s = time.perf_counter() - loop_started
    return RunResult(Path(log_path), recorder.log, controller_ns(execution), loop_s)
