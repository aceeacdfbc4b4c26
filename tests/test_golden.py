"""Golden-log regression: every paper scenario, regenerated, matches its log in logs/golden/.

Tolerances: rtol = atol = 1e-9 (cosim.analysis.compare's defaults). On the same machine a run is
bit-identical to its golden log; the tolerance absorbs last-bit differences of the C library's
transcendental functions elsewhere. After a deliberate change of behaviour, rewrite the golden
logs with `python -m pytest tests/test_golden.py --update-golden` and commit them.
"""

from __future__ import annotations

import shutil

import pytest

from conftest import GOLDEN, SCENARIOS
from cosim.analysis.replay import replay_controllers, replay_full
from cosim.log.logfile import read_log
from cosim.loop.scenario import load
from cosim.loop.run import run
from cosim.analysis.testing import assert_log_matches

PAPER = ["sync_off", "sync_on", "heol_nominal", "heol_perturbed", "mfpc_nominal", "mfpc_perturbed"]


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory, fmus, update_golden):
    folder = tmp_path_factory.mktemp("golden")
    paths = {}
    for name in PAPER:
        scenario, text = load(SCENARIOS / f"{name}.toml")
        paths[name] = folder / f"{name}.mcap"
        run(scenario, text, paths[name], fmu=fmus[scenario.simulation.fmi_version])
        if update_golden:
            GOLDEN.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(paths[name], GOLDEN / f"{name}.mcap")
    return paths


@pytest.mark.parametrize("name", PAPER)
def test_matches_its_golden_log(regenerated, name):
    assert_log_matches(regenerated[name], GOLDEN / f"{name}.mcap")


@pytest.mark.parametrize("name", PAPER)
def test_replay_of_the_golden_log(tmp_path, fmus, name):
    golden = GOLDEN / f"{name}.mcap"
    assert_log_matches(replay_full(read_log(golden), tmp_path / "replay.mcap", fmu=fmus[2]), golden)


@pytest.mark.parametrize("name", PAPER)
def test_controllers_only_replay_of_the_golden_log(tmp_path, name):
    golden = GOLDEN / f"{name}.mcap"
    assert_log_matches(replay_controllers(read_log(golden), tmp_path / "replay.mcap"), golden)


@pytest.mark.parametrize("name", ["heol_nominal", "mfpc_perturbed"])
def test_controllers_only_replay_fails_when_a_gain_changes(tmp_path, name):
    import dataclasses

    scenario, _ = load(SCENARIOS / f"{name}.toml")
    changed = dataclasses.replace(scenario.controller, window_s=scenario.controller.window_s * 1.2)
    out = replay_controllers(read_log(GOLDEN / f"{name}.mcap"), tmp_path / "replay.mcap",
                             dataclasses.replace(scenario, controller=changed))
    with pytest.raises(AssertionError, match=r"first divergence: t = \d+\.\d\d s, /(controller|plant)\."):
        assert_log_matches(out, GOLDEN / f"{name}.mcap")
