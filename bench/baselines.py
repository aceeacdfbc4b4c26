"""HEOL and MFPC against the baselines (pure pursuit, nonlinear MPC) behind the same planner.

    python bench/baselines.py [--runs N] [--nmpc-runs M] [--workers K]

Each controller drives heol_perturbed's geometry (R1, circle (10, 0) R = 1 m, margin 0.5 m,
noise 0.1 m, p in [-0.5, 0.5] every 1 s) over the same disturbance and noise seeds (campaign
seed 0); MFPC keeps its own tuning and passes on the right. Prints one row per controller:
success rate, worst clearance, median RMS error, and the controllers' mean us per step.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from cosim.campaigns import campaign
from cosim.cli import resolve_scenario
from cosim.loop.scenario import Nmpc, PurePursuit, load
from fmu_plant.build import cached_fmu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--nmpc-runs", type=int, default=20, help="NMPC solves IPOPT problems: fewer runs")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    heol, _ = load(resolve_scenario("heol_perturbed"))
    mfpc, _ = load(resolve_scenario("mfpc_perturbed"))
    cases = [("HEOL", heol, args.runs), ("MFPC", mfpc, args.runs),
             ("pure pursuit", dataclasses.replace(heol, controller=PurePursuit()), args.runs),
             ("NMPC", dataclasses.replace(heol, controller=Nmpc()), args.nmpc_runs)]
    fmu = cached_fmu(heol.simulation.fmi_version)
    print(f"{'controller':<13} {'runs':>5} {'success':>8} {'worst clear [m]':>15} {'RMS err [m]':>11} "
          f"{'ctrl [us/step]':>14} {'wall [s]':>8}")
    for name, scenario, runs in cases:
        started = time.perf_counter()
        plan = campaign.Plan(campaign.plain(campaign.to_dict(scenario)), 0, (), "master", str(fmu))
        tally = campaign.Tally()
        for row, timing in campaign.run_local(plan, range(runs), args.workers, chunk=2):
            tally.add(row, timing, scenario.n_steps + 1)
        s = tally.summary()
        print(f"{name:<13} {runs:>5} {s['success_rate']:>8.1%} {s['worst_clearance_m']:>15.3f} "
              f"{s['median_rms_error_m']:>11.3f} {s['ctrl_mean_us']:>14.1f} {time.perf_counter() - started:>8.1f}")


if __name__ == "__main__":
    main()
