"""Running scenarios for the tests: bundled ones, or variations of them, into a folder."""

from __future__ import annotations

import dataclasses

from conftest import SCENARIOS
from cosim.log.logfile import read_log
from cosim.analysis.metrics import compute
from cosim.loop.scenario import load, parse
from cosim.loop.run import run


def run_scenario(folder, name: str, fmus, text: str | None = None, label: str | None = None, **changes):
    """Run a bundled scenario (or TOML text), with dataclass fields replaced; (log, metrics)."""
    if text is None:
        scenario, text = load(SCENARIOS / f"{name}.toml")
    else:
        scenario = parse(text, name)
    scenario = dataclasses.replace(scenario, **changes)
    path = folder / f"{label or name}.mcap"
    run(scenario, text, path, fmu=fmus[scenario.simulation.fmi_version])
    log = read_log(path)
    return log, compute(log)


def with_seeds(scenario_name: str, seed: int):
    """Disturbance and noise seeds for a campaign-like test."""
    scenario, _ = load(SCENARIOS / f"{scenario_name}.toml")
    return {"disturbance": dataclasses.replace(scenario.disturbance, seed=seed),
            "noise": dataclasses.replace(scenario.noise, seed=1000 + seed)}
