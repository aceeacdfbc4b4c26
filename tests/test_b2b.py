"""`cosim b2b`: model in the loop (the Python blocks) against software in the loop (the native
controller FMU through FMI, cosim/analysis/fmu_back_to_back.py) on the same closed loop: every
bundled scenario but NMPC, both FMI versions, every output at every step; the report and the
exit codes."""

from __future__ import annotations

import dataclasses

import pytest

from conftest import SCENARIOS
from cosim.analysis import fmu_back_to_back
from cosim.loop.scenario import PurePursuit, bundled_scenarios, load
from cosim.native.fmu import cached_fmu
from test_cli import cosim

NATIVE = [name for name, path in sorted(bundled_scenarios().items()) if load(path)[0].controller.kind != "nmpc"]


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("name", NATIVE)
def test_every_output_of_the_native_fmu_equals_the_python_blocks_at_every_step(fmus, native_fmu, name, version):
    scenario, _ = load(SCENARIOS / f"{name}.toml")
    scenario = dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation, fmi_version=version))
    report = fmu_back_to_back.run(scenario, fmus[version], native_fmu(name, version))
    assert report.ok, fmu_back_to_back.format_report(report)
    assert report.steps == scenario.n_steps + 1
    assert all(d.compared == report.steps for d in report.outputs.values())
    assert max(d.worst for d in report.outputs.values()) == 0.0  # the same bits, in fact
    if scenario.obstacles:
        assert report.outputs["path"].compared and report.outputs["mode"].compared


def test_pure_pursuit_has_no_estimates_to_compare(fmus):
    scenario, _ = load(SCENARIOS / "heol_nominal.toml")
    scenario = dataclasses.replace(scenario, controller=PurePursuit())
    report = fmu_back_to_back.run(scenario, fmus[2], cached_fmu(scenario, 2))
    assert report.ok, fmu_back_to_back.format_report(report)
    assert report.outputs["Fhat_x"].compared == 0 and report.outputs["u2"].compared == report.steps
    assert "(not an output of the Python tracker)" in fmu_back_to_back.format_report(report)


def test_a_difference_is_reported_at_its_first_step(fmus, native_fmu):
    """Another scenario's FMU (mfpc_perturbed's) against heol_nominal's blocks."""
    scenario, _ = load(SCENARIOS / "heol_nominal.toml")
    report = fmu_back_to_back.run(scenario, fmus[2], native_fmu("mfpc_perturbed"))
    assert not report.ok
    u1 = report.outputs["u1"]
    assert u1.first_k == 0 and u1.worst > 0.1 and u1.example[0] != u1.example[1]
    text = fmu_back_to_back.format_report(report)
    assert "OUTSIDE tolerance: first at step 0 (t = 0.00 s)" in text


def test_the_command_exits_0_within_tolerance_1_outside_2_on_bad_input(tmp_path, fmus, native_fmu):
    done = cosim("b2b", "sync_on", "--fmi", "3")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("b2b sync_on (FMI 3)") and lines[-1] == "within tolerance"
    assert sum(line.strip().endswith(" ok") for line in lines) == 16
    outside = cosim("b2b", "heol_nominal", "--fmu", native_fmu("mfpc_perturbed"))
    assert outside.returncode == 1 and "OUTSIDE tolerance: first at step 0" in outside.stdout
    nmpc = tmp_path / "nmpc.toml"
    nmpc.write_text('[controller]\nkind = "nmpc"\n')
    for args, message in (((nmpc,), "cosim: nmpc: cosim b2b: the NMPC baseline has no native controller"),
                          (("heol_nominal", "--tol", "nan"), "cosim: --tol nan: must be a finite number >= 0"),
                          (("heol_nominal", "--fmu", fmus[2]), "is not a native controller FMU of this project"),
                          (("heol_nominal", "--fmu", native_fmu("heol_nominal", 3), "--fmi", "2"), "contradicts")):
        result = cosim("b2b", *args)
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert message in result.stderr and result.stdout == ""
