"""The exported SSP in a third toolchain: Ecos (ecospy, which needs the system library libtbb 12)
loads the archive, applies the parameter set `initial_values` (Ecos applies the set named at
init) and runs it for the whole stop time; the native controller FMU and the plant FMU (the
FMI 3.0 pair, and the FMI 2.0 pair) give at every step the values of `cosim run` with
schedule = "jacobi".

Ecos's values read after step j are those libcosim gives (tests/test_ssp_libcosim.py)."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest
from ecospy.EcosSimulation import EcosSimulation

from cosim.log.logfile import read_log
from cosim.ssp.ssd import PARAMETER_SET


@pytest.mark.parametrize("name, fmi_version", [("mfpc_perturbed", 3), ("heol_nominal", 2)])
def test_ecos_runs_the_exported_ssp_like_our_jacobi_schedule(exported, scenario_logs, name, fmi_version, tmp_path,
                                                            monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # Ecos unpacks the archive there, and leaves it
    ssp = exported(name, fmi_version) / f"{name}.ssp"
    with zipfile.ZipFile(ssp) as archive:  # the native controller FMU: C, no Python
        controller = zipfile.ZipFile(io.BytesIO(archive.read(f"resources/{name}_controller_fmi{fmi_version}.fmu")))
        assert any(n.endswith("/DubinsControllers.so") for n in controller.namelist())
    reference = read_log(scenario_logs(name, "jacobi", fmi_version))
    plant, controller = reference["/plant"], reference["/controller"]
    n = len(plant["x"]) - 1
    simulation = EcosSimulation(step_size=0.01, ssp_path=str(ssp))
    try:
        simulation.init(parameter_set=PARAMETER_SET)
        rows = []
        for _ in range(n):
            simulation.step()
            rows.append([simulation.get_real(f"plant::{v}") for v in ("x", "y")]
                        + [simulation.get_real(f"controller::{v}") for v in ("u1", "u2")])
        assert simulation.get_time() == pytest.approx(n * 0.01, abs=1e-9)
    finally:
        simulation.terminate()
        simulation.free()
    x, y, u1, u2 = np.array(rows).T
    worst = {"x": np.max(np.abs(x - plant["x"][1:])), "y": np.max(np.abs(y - plant["y"][1:])),
             "u1": np.max(np.abs(u1 - controller["u1"][:-1])), "u2": np.max(np.abs(u2 - controller["u2"][:-1]))}
    assert max(worst.values()) <= 1e-9, worst
    assert np.ptp(y) > 1.0
