"""Campaign throughput, side by side in one run: N runs of heol_perturbed (no log kept) on 2
local worker processes and on a 2-worker Dask LocalCluster, against the ideal, which is
N x the loop time of one unlogged run / 2 (two cores doing nothing but closed loops).

The loop time of one run, measured alone in this process, moves by a third from one minute to
the next on a shared VM; so the campaigns' own loops (each run times its Execution.run) give a
second ideal, the sum of those loops / 2, measured under the same load as the campaign.

    python bench/campaign_throughput.py [--runs N] [--no-dask]

Goals: local within 1.2x of the ideal, Dask within 1.25x of local.
"""

from __future__ import annotations

import argparse
import statistics
import time

from cosim.campaigns import campaign
from cosim.cli import resolve_scenario
from cosim.fmi.fmu import Fmu
from cosim.log.recorder import SignalRecorder
from cosim.loop.scenario import from_dict, load, to_record
from cosim.loop.blocks import plant_parameters, system
from cosim.loop.run import plant_block
from fmu_plant.build import cached_fmu


def _loop_s(scenario, fmu, repeat: int = 20) -> float:
    """The median wall time of the stepping loop (Execution.run) of one unlogged run, as a
    campaign worker runs it: FMU instance reused, signals recorded in memory."""
    instance = Fmu(fmu, instance_name="plant")
    times = []
    try:
        for index in range(repeat):
            task = campaign.tasks(scenario, index + 1, 0, [], fmu)[index]
            run, _ = campaign.run_scenario(from_dict(task[0]), 0, index, [])
            recorder = SignalRecorder({"scenario": to_record(run)})
            execution = system(run, plant_block(instance, plant_parameters(run)), [recorder])
            started = time.perf_counter()
            execution.run()
            times.append(time.perf_counter() - started)
    finally:
        instance.free()
    return statistics.median(times[2:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--no-dask", action="store_true", help="leave out the Dask LocalCluster")
    args = parser.parse_args()
    scenario, _ = load(resolve_scenario("heol_perturbed"))
    fmu = cached_fmu(scenario.simulation.fmi_version)
    one = _loop_s(scenario, fmu)
    ideal = args.runs * one / 2
    engines = [("local processes, 2 workers", lambda t: campaign.run_local(t, 2))]
    if not args.no_dask:
        engines.append(("Dask LocalCluster, 2 workers", lambda t: campaign.run_dask(t, "local", 2)[0]))
    elapsed, loops = {}, {}
    for label, engine in engines:
        tasks = campaign.tasks(scenario, args.runs, 0, [], fmu)
        started = time.perf_counter()
        results = engine(tasks)
        elapsed[label] = time.perf_counter() - started
        loops[label] = sum(timing["loop_s"] for _, timing in results) / 2
    print(f"loop of one unlogged run of heol_perturbed: {one * 1e3:.1f} ms (median in this process)")
    print(f"{'engine':<30} {'runs':>5} {'time [s]':>9} {'runs/s':>7} {'x ideal':>8} {'x own loops':>12}")
    print(f"{'ideal (2 cores, loops only)':<30} {args.runs:>5} {ideal:>9.1f} {args.runs / ideal:>7.1f} {1.0:>8.2f}")
    for label, seconds in elapsed.items():
        print(f"{label:<30} {args.runs:>5} {seconds:>9.1f} {args.runs / seconds:>7.1f} {seconds / ideal:>8.2f} "
              f"{seconds / loops[label]:>12.2f}")
    local = elapsed["local processes, 2 workers"]
    print(f"local / ideal {local / ideal:.2f} (goal <= 1.20)")
    if "Dask LocalCluster, 2 workers" in elapsed:
        print(f"dask / local {elapsed['Dask LocalCluster, 2 workers'] / local:.2f} (goal <= 1.25)")


if __name__ == "__main__":
    main()
