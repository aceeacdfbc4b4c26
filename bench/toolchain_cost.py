"""Cost of one communication step of the exported heol_nominal closed loop in each toolchain,
in one process, medians of N runs of the whole 20 s (2000 steps), the runs taking turns:

- libcosim (libcosimpy) running the SSP archive: both FMUs, stepped by its fixed-step algorithm;
- our master running the same archive (`cosim run x.ssp`): with its MCAP log, and without;
- our master running the scenario (Python blocks, the plant FMU): with its MCAP log
  (`cosim run heol_nominal`), and without; and with the native controller FMU in place of the
  blocks (`cosim run heol_nominal --controllers native`), with its log.

    python bench/toolchain_cost.py [--repeat N] [--python]

The SSP holds the native controller FMU (C), or with --python the Python one, which runs the
controllers in this same interpreter (pythonfmu embeds the host's Python): then the difference
between the SSP rows and the scenario rows is the cost of the FMI layers around the Python blocks.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

from cosim.export.closed_loop import export
from cosim.fmi.fmu import Fmu
from cosim.loop.blocks import plant_parameters, system
from cosim.loop.run import plant_block, run
from cosim.loop.scenario import bundled_scenarios, load
from cosim.ssp.run import run_ssp
from cosim.ssp.system import load as load_system
from fmu_plant.build import cached_fmu


def libcosim_s(ssp: Path, n_steps: int) -> float:
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssp))
    started = time.perf_counter()
    for _ in range(n_steps):
        execution.step()
    return time.perf_counter() - started


def ssp_unlogged_s(ssp: Path) -> float:
    with load_system(ssp) as loaded:
        execution = loaded.execution("jacobi")
        started = time.perf_counter()
        execution.run()
        return time.perf_counter() - started


def scenario_unlogged_s(scenario) -> float:
    with Fmu(cached_fmu(scenario.simulation.fmi_version)) as fmu:
        execution = system(scenario, plant_block(fmu, plant_parameters(scenario)), [], timing=False)
        started = time.perf_counter()
        execution.run()
        return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--python", action="store_true", help="the SSP with the Python controller FMU")
    args = parser.parse_args()
    scenario, text = load(bundled_scenarios()["heol_nominal"])
    n = scenario.n_steps
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        ssp = export(scenario, text, folder, python=args.python)["ssp"]
        cases = {
            "libcosim, SSP (both FMUs)": lambda: libcosim_s(ssp, n),
            "our master, SSP, MCAP log": lambda: run_ssp(ssp, folder / "ssp.mcap", schedule="jacobi").loop_s,
            "our master, SSP, no log": lambda: ssp_unlogged_s(ssp),
            "our master, scenario, MCAP log": lambda: run(scenario, text, folder / "scenario.mcap").loop_s,
            "our master, scenario, no log": lambda: scenario_unlogged_s(scenario),
            "our master, native controllers, MCAP log": lambda: run(scenario, text, folder / "native.mcap",
                                                                   controllers="native").loop_s,
        }
        times = {label: [] for label in cases}
        for _ in range(args.repeat):
            for label, case in cases.items():
                times[label].append(case())
                for log in folder.glob("*.mcap"):
                    log.unlink()
    print(f"heol_nominal, {n} steps of {scenario.simulation.step_s} s, median of {args.repeat} runs, "
          f"{'Python' if args.python else 'native'} controller FMU in the SSP")
    print(f"{'toolchain':<42} {'us/step':>8}")
    for label, values in times.items():
        print(f"{label:<42} {statistics.median(values) / n * 1e6:>8.1f}")


if __name__ == "__main__":
    main()
