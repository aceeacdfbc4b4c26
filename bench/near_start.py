"""Starts inside a danger zone, close to the obstacle (cosim/campaigns/robustness.py, run_near):
every seed at every direction round the obstacle and distance from its boundary, on 2 local
workers; seed i takes obstacle i % 8 of robustness.near_obstacles (5 circles, 3 convex
polygons on or near R1) and synchronisation on for odd i // 8, with the paper's wind
(p in [-0.5, 0.5], held 1 s) and noise (0.1 m). Prints, per controller, the collisions, the
worst clearance, the worst clearance per distance of start and the collisions per obstacle.

    python bench/near_start.py [--seeds N] [--controllers mfpc,heol] [--failures]
"""

from __future__ import annotations

import argparse
import time

from cosim.campaigns import robustness
from fmu_plant.build import cached_fmu

ANGLES_DEG = tuple(range(0, 360, 30))
DISTANCES_M = (0.05, 0.1, 0.2, 0.3, 0.39, 0.5)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=200, help="seeds per start offset (default 200)")
    parser.add_argument("--controllers", default="mfpc,heol", help="comma-separated (default mfpc,heol)")
    parser.add_argument("--failures", action="store_true", help="list the runs that collided")
    args = parser.parse_args()
    fmu = cached_fmu(2)
    print(f"grid: {len(ANGLES_DEG)} directions (every 30 deg) x distances {DISTANCES_M} m x {args.seeds} seeds")
    print(f"{'controller':<10} {'runs':>6} {'collisions':>10} {'worst clear [m]':>15} "
          + " ".join(f"{f'd={d:g}':>7}" for d in DISTANCES_M) + f" {'time [s]':>8}")
    for controller in args.controllers.split(","):
        started = time.perf_counter()
        rows = robustness.run_near(controller, range(args.seeds), ANGLES_DEG, DISTANCES_M, fmu)
        elapsed = time.perf_counter() - started
        worst = {d: min(r["clearance_m"] for r in rows if r["distance_m"] == d) for d in DISTANCES_M}
        print(f"{controller:<10} {len(rows):>6} {sum(r['collision'] for r in rows):>10} "
              f"{min(r['clearance_m'] for r in rows):>15.3f} " + " ".join(f"{worst[d]:>7.3f}" for d in DISTANCES_M)
              + f" {elapsed:>8.1f}", flush=True)
        names = robustness.near_obstacle_names()
        print(" " * 11 + "collisions per obstacle: " + ", ".join(
            f"{name} {sum(r['collision'] for r in rows if r['obstacle'] == i)}/{sum(r['obstacle'] == i for r in rows)}"
            for i, name in enumerate(names)), flush=True)
        if args.failures:
            for row in rows:
                if row["collision"]:
                    print("   ", {k: round(v, 3) if isinstance(v, float) else v for k, v in row.items()})


if __name__ == "__main__":
    main()
