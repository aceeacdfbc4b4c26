"""Campaign throughput, side by side in one run on the same draws (N runs of heol_perturbed, no
log kept): the master with the Python controllers, the master with the native controller FMU,
the native engine (each run's closed loop compiled: the plant's model and the C controllers) on 2
local workers, and the native engine on a 2-worker Dask LocalCluster (its start included). The last line is `ratio F`: the native
engine's runs/s on 2 local workers over the master's with the Python controllers (goal: F >= 20).

    python bench/campaign_throughput.py [--runs N] [--master-runs M] [--no-dask]

The master's runs/s is measured on M runs (fewer: they are slow), the others on N.
"""

from __future__ import annotations

import argparse
import time

from cosim.campaigns import campaign
from cosim.loop.scenario import load, to_dict
from cosim.native.build import cached_library
from cosim.native.fmu import cached_fmu as cached_controller_fmu
from cosim.cli.checks import resolve_scenario
from fmu_plant.build import cached_fmu


def runs_per_s(plan, runs: int, workers: int = 2, dask: bool = False) -> float:
    started = time.perf_counter()
    if dask:
        results = campaign.run_dask(plan, range(runs), "local", workers, chunk=64)
        next(results)  # the cluster's worker count
    else:
        results = campaign.run_local(plan, range(runs), workers, chunk=64 if plan.engine == "native" else 4)
    rows = [row for row, _ in results]
    assert len(rows) == runs and not any(row["error"] for row in rows)
    return runs / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20_000, help="native runs (default 20000)")
    parser.add_argument("--master-runs", type=int, default=1000, help="master runs (default 1000)")
    parser.add_argument("--no-dask", action="store_true", help="leave out the Dask LocalCluster")
    args = parser.parse_args()
    scenario, _ = load(resolve_scenario("heol_perturbed"))
    fmu = cached_fmu(scenario.simulation.fmi_version)
    cached_library()
    base = campaign.plain(to_dict(scenario))
    master = campaign.Plan(base, 0, (), "master", str(fmu))
    master_native = campaign.Plan(base, 0, (), "master", str(fmu), str(cached_controller_fmu(scenario, 2)))
    native = campaign.Plan(base, 0, (), "native")
    figures = {"master, Python controllers, 2 local workers": (runs_per_s(master, args.master_runs), args.master_runs),
               "master, native controller FMU, 2 local workers": (runs_per_s(master_native, args.master_runs),
                                                                   args.master_runs),
               "native engine, 2 local workers": (runs_per_s(native, args.runs), args.runs)}
    if not args.no_dask:
        figures["native engine, Dask LocalCluster, 2 workers"] = (runs_per_s(native, args.runs, dask=True), args.runs)
    print(f"{'engine':<46} {'runs':>7} {'runs/s':>8} {'ms/run/core':>12}")
    for label, (rate, runs) in figures.items():
        print(f"{label:<46} {runs:>7} {rate:>8.1f} {2000.0 / rate:>12.2f}")
    ratio = figures["native engine, 2 local workers"][0] / figures["master, Python controllers, 2 local workers"][0]
    print(f"ratio {ratio:.1f}")


if __name__ == "__main__":
    main()
