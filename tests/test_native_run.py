"""`cosim run --controllers native`: the master steps the scenario's native controller FMU as one
sampled block in place of the three Python blocks (cosim/loop/native.py), and the log keeps its
contract: the same channels, fields, field order and types, so that it matches the Python run's
golden log under compare's default tolerances, and here record for record (but its extra
`fmu.controllers` record) on the machine that wrote the golden logs."""

from __future__ import annotations

import dataclasses

import pytest

from conftest import GOLDEN, SCENARIOS
from cosim.analysis.compare import compare, format_report
from cosim.analysis.testing import log_records
from cosim.log.logfile import read_log
from cosim.loop.run import run
from cosim.loop.scenario import load
from test_cli import cosim
from test_golden import PAPER

EXTRA = "fmu.controllers"


def _native_run(folder, name: str, schedule: str | None = None, fmi_version: int | None = None):
    scenario, text = load(SCENARIOS / f"{name}.toml")
    simulation = scenario.simulation
    scenario = dataclasses.replace(scenario, simulation=dataclasses.replace(
        simulation, schedule=schedule or simulation.schedule, fmi_version=fmi_version or simulation.fmi_version))
    path = folder / f"{name}-native-{scenario.simulation.schedule}-fmi{scenario.simulation.fmi_version}.mcap"
    run(scenario, text, path, controllers="native")
    return path


def _assert_matches(new, golden) -> None:
    report = compare(read_log(new), read_log(golden))
    assert report.ok, format_report(report, str(new), str(golden))


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("name", PAPER)
def test_a_native_run_matches_the_golden_log_of_the_python_run(tmp_path, fmus, name, version):
    path = _native_run(tmp_path, name, fmi_version=version)
    _assert_matches(path, GOLDEN / f"{name}.mcap")
    log = read_log(path)
    assert log.metadata[EXTRA]["fmi_version"] == f"{version}.0" and len(log.metadata[EXTRA]["sha256"]) == 64
    assert set(log.signals) == {"/plant", "/sensor", "/planner", "/controller"}
    if version == 2:  # the golden logs' plant: every record the same bytes, but the controllers' identity
        kept = [r for r in log_records(path) if r[:2] != ("metadata", EXTRA)]
        assert kept == log_records(GOLDEN / f"{name}.mcap")


@pytest.mark.parametrize("name", [*PAPER, "heol_track"])
def test_a_native_jacobi_run_matches_the_python_jacobi_run(tmp_path, fmus, scenario_logs, name):
    """Under jacobi the plant steps with the commands of the step before, with the FMU as with
    the Python blocks."""
    path = _native_run(tmp_path, name, schedule="jacobi")
    _assert_matches(path, scenario_logs(name, "jacobi"))
    kept = [r for r in log_records(path) if r[:2] != ("metadata", EXTRA)]
    assert kept == log_records(scenario_logs(name, "jacobi"))


def test_a_native_run_of_the_tracking_scenario_matches_its_python_run(tmp_path, fmus, scenario_logs):
    _assert_matches(_native_run(tmp_path, "heol_track"), scenario_logs("heol_track", "gauss-seidel"))


def test_the_command_runs_the_native_controllers_and_compare_passes(tmp_path, fmus):
    out = tmp_path / "native.mcap"
    result = cosim("run", "mfpc_perturbed", "--controllers", "native", "--out", out)
    assert result.returncode == 0, result.stderr
    assert "mfpc_perturbed" in result.stdout and out.is_file()
    compared = cosim("compare", out, GOLDEN / "mfpc_perturbed.mcap")
    assert compared.returncode == 0 and "within tolerance" in compared.stdout, compared.stdout


def test_native_controllers_refuse_the_nmpc_baseline_and_an_ssp_in_one_line(tmp_path, exported):
    scenario = tmp_path / "nmpc.toml"
    scenario.write_text('[reference]\nkind = "R1"\n\n[controller]\nkind = "nmpc"\n')
    result = cosim("run", scenario, "--controllers", "native", "--out", tmp_path / "n.mcap")
    assert result.returncode == 2 and result.stderr.strip() == (
        "cosim: nmpc: --controllers native: the NMPC baseline has no native controller (its solver is casadi); "
        "run it with the Python controllers")
    ssp = exported("heol_nominal") / "heol_nominal.ssp"
    result = cosim("run", ssp, "--controllers", "native", "--out", tmp_path / "s.mcap")
    assert result.returncode == 2 and result.stderr.strip() == \
        "cosim: --controllers goes with a scenario, not with an SSP system (heol_nominal.ssp)"
    assert not (tmp_path / "n.mcap").exists() and not (tmp_path / "s.mcap").exists()
