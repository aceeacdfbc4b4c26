"""Campaign throughput: runs per second of heol_perturbed with 1 and 2 local workers (and a
2-worker Dask LocalCluster), no log kept; and the time of 1000 runs on 2 workers.

    python bench/campaign_throughput.py [--runs N] [--dask]
"""

from __future__ import annotations

import argparse
import time

from cosim import campaign
from cosim.cli import resolve_scenario
from cosim.scenario import load
from fmu_plant.build import cached_fmu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--dask", action="store_true", help="also on a 2-worker Dask LocalCluster")
    args = parser.parse_args()
    scenario, _ = load(resolve_scenario("heol_perturbed"))
    fmu = cached_fmu(scenario.simulation.fmi_version)
    engines = [("local, 1 worker", lambda t: campaign.run_local(t, 1)),
               ("local, 2 workers", lambda t: campaign.run_local(t, 2))]
    if args.dask:
        engines.append(("Dask LocalCluster, 2 workers", lambda t: campaign.run_dask(t, "local", 2)))
    for label, engine in engines:
        tasks = campaign.tasks(scenario, args.runs, 0, [], fmu)
        started = time.perf_counter()
        engine(tasks)
        elapsed = time.perf_counter() - started
        print(f"{label:<30} {args.runs} runs in {elapsed:6.1f} s: {args.runs / elapsed:5.1f} runs/s")
    tasks = campaign.tasks(scenario, 1000, 0, [], fmu)
    started = time.perf_counter()
    campaign.run_local(tasks, 2)
    print(f"1000 runs of heol_perturbed on 2 workers: {time.perf_counter() - started:.1f} s (target: 60 s)")


if __name__ == "__main__":
    main()
