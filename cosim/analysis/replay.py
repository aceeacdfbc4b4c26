"""Replaying a log: the scenario it embeds run again, or its plant outputs fed to fresh
controller blocks (no FMU), each compared with the log."""

from __future__ import annotations

from pathlib import Path

from cosim.log.recorder import Log
from cosim.log.mcap_log import McapLogger
from cosim.loop.blocks import PLANT_INPUTS, PLANT_OUTPUTS, system
from cosim.loop.scenario import Scenario, from_record, to_record
from cosim.loop.scene import Scene
from cosim.loop.run import run


class LoggedPlant:
    """A simulator block that plays back the plant outputs of a log, step by step."""

    name = "plant"
    inputs = PLANT_INPUTS
    outputs = PLANT_OUTPUTS
    defaults = {signal: 0.0 for signal in PLANT_INPUTS}

    def __init__(self, log: Log, step_s: float):
        plant = log["/plant"]
        self.step_s = step_s
        self.rows = [dict(zip(PLANT_OUTPUTS, values)) for values in zip(*(plant[name].tolist() for name in PLANT_OUTPUTS))]

    def read(self, t: float) -> dict[str, float]:
        return self.rows[round(t / self.step_s)]

    def advance(self, t: float, h: float, inputs) -> None:
        pass


def replay_full(log: Log, out: Path, scenario: Scenario | None = None, fmu: Path | None = None,
                origin: str = "log") -> Path:
    """Run the scenario embedded in the log (or `scenario`) again, writing `out`."""
    scenario = scenario or from_record(log.metadata["scenario"], origin)
    text = log.attachments.get("scenario.toml", b"").decode()
    run(scenario, text, out, fmu=fmu)
    return out


def replay_controllers(log: Log, out: Path, scenario: Scenario | None = None, origin: str = "log") -> Path:
    """Feed the logged plant outputs to fresh controller blocks, writing `out` (no FMU)."""
    scenario = scenario or from_record(log.metadata["scenario"], origin)
    metadata = {name: log.metadata[name] for name in ("versions", "fmu") if name in log.metadata}
    logger = McapLogger(out, {"scenario": to_record(scenario), **metadata}, extras=[Scene(scenario)])
    system(scenario, LoggedPlant(log, scenario.simulation.step_s), [logger], timing=False).run()
    return out
