"""Robustness over a broad geometry (cosim/campaigns/robustness.py says what is drawn): for HEOL and MFPC,
N runs each on 2 local workers; prints the success rate, the worst clearance, the worst
tracking error after the last bypass, the peak speed and the time on MFPC's heading clamp.

    python bench/robustness.py [--runs N] [--seed S] [--failures]
"""

from __future__ import annotations

import argparse
import time

from cosim.campaigns import robustness
from fmu_plant.build import cached_fmu


def _share(value: float) -> str:
    """A share of the steps, 9 wide; '-' where there is none (HEOL has no heading clamp)."""
    return f"{value:>9.1%}" if value == value else f"{'-':>9}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs per controller (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    parser.add_argument("--failures", action="store_true", help="list the runs that collided")
    args = parser.parse_args()
    fmu = cached_fmu(2)
    print(f"{'controller':<10} {'runs':>5} {'success':>8} {'worst clear [m]':>15} {'worst err after [m]':>19} "
          f"{'peak u1 [m/s]':>13} {'min u1 [m/s]':>12} {'clamp max':>9} {'clamp med':>9} {'time [s]':>8}")
    for controller in robustness.CONTROLLERS:
        started = time.perf_counter()
        rows = robustness.run(controller, args.runs, args.seed, fmu)
        elapsed = time.perf_counter() - started
        s = robustness.table(rows)
        print(f"{controller:<10} {s['runs']:>5} {s['success_rate']:>8.1%} {s['worst_clearance_m']:>15.3f} "
              f"{s['worst_error_after_bypass_m']:>19.3f} {s['peak_u1_m_per_s']:>13.2f} {s['min_u1_m_per_s']:>12.2f} "
              f"{_share(s['max_time_on_clamp'])} {_share(s['median_time_on_clamp'])} {elapsed:>8.1f}", flush=True)
        if args.failures:
            for row in rows:
                if row["collision"]:
                    print("   ", {k: round(v, 3) if isinstance(v, float) else v for k, v in row.items()})


if __name__ == "__main__":
    main()
