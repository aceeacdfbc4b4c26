"""The FMI 2.0 FMU in an independent master, libcosim (DNV/OSP), gives the outputs fmpy gives."""

from __future__ import annotations

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from cosim.fmi.fmu import Fmu
from plant_runs import OUTPUTS, inputs, run

PARAMETERS = {"x0": 0.5, "y0": -1.0, "p_amplitude": 0.5, "p_hold": 0.37, "p_seed": 21,
              "noise_std": 0.1, "noise_seed": 8}
N = 500


def _libcosim_run(path) -> list[dict]:
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(10_000_000)  # 0.01 s in ns
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name="plant"))
    with Fmu(path) as fmu:
        vr = {name: fmu.variables[name].valueReference for name in fmu.variables}
        for name, value in PARAMETERS.items():
            if isinstance(value, int):
                execution.integer_initial_value(index, vr[name], value)
            else:
                execution.real_initial_value(index, vr[name], value)
    override = CosimManipulator.create_override()
    execution.add_manipulator(override)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    out_vrs = [vr[name] for name in OUTPUTS]
    records = []
    for j in range(N):
        override.slave_real_values(index, [vr["u1"], vr["u2"]], list(inputs(j)))
        assert execution.step()
        records.append(dict(zip(OUTPUTS, observer.last_real_values(index, out_vrs))))
    return records


def test_libcosim_and_fmpy_agree(fmus):
    expected = run(fmus[2], N, parameters=PARAMETERS)[1:]
    got = _libcosim_run(fmus[2])
    worst = max(abs(a[k] - b[k]) for a, b in zip(got, expected) for k in OUTPUTS)
    assert worst < 1e-12
    assert got[-1]["x"] != expected[0]["x"]
