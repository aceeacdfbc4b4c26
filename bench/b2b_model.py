"""Back-to-back at the model level, at scale: the Python controller blocks and the C controllers
(cosim/analysis/back_to_back.py) on N robustness draws per controller (HEOL, MFPC, and pure
pursuit on HEOL's draws) and N varied multi-obstacle draws, on 2 local workers; prints per set
the runs, steps and values compared, the runs with any difference, the worst difference per
output, and the cost per step of each chain.

    python bench/b2b_model.py [--runs N] [--workers K]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from concurrent.futures import ProcessPoolExecutor

SETS = ("heol", "mfpc", "pure_pursuit", "varied")


def scenario_of(kind: str, index: int):
    from cosim.analysis.back_to_back import varied_scenario
    from cosim.campaigns import robustness
    from cosim.loop.scenario import PurePursuit

    if kind == "varied":
        return varied_scenario(index)
    scenario, _ = robustness.draw(robustness.base_scenario("heol" if kind == "pure_pursuit" else kind), 0, index)
    return dataclasses.replace(scenario, controller=PurePursuit()) if kind == "pure_pursuit" else scenario


def compare(task):
    """(set, index, FMU, library) -> (index, Comparison or None when the draw is refused)."""
    from cosim.analysis.back_to_back import run
    from cosim.errors import ScenarioError

    kind, index, fmu, library = task
    try:
        scenario = scenario_of(kind, index)
    except ScenarioError:
        return index, None
    return index, run(scenario, fmu, library)


def step_costs(library) -> tuple[float, float]:
    """Microseconds per step of the Python chain and of the C chain (through ctypes, outputs
    as a struct), fed heol_nominal's positions from a run of the Python loop."""
    import math

    from cosim.loop.blocks import ControllerChain
    from cosim.loop.scenario import bundled_scenarios, load
    from cosim.native.binding import NativeControllers

    scenario, _ = load(bundled_scenarios()["heol_nominal"])
    chain, native = ControllerChain(scenario), NativeControllers(scenario, library=library)
    positions, x, y = [], 0.0, 0.0
    for k in range(scenario.n_steps + 1):
        positions.append((x, y))
        command = chain.step(k, k * 0.01, {"x_meas": x, "y_meas": y})["controller"]
        x, y = x + 0.01 * command["u1"] * math.cos(command["u2"]), y + 0.01 * command["u1"] * math.sin(command["u2"])
    chain = ControllerChain(scenario)
    started = time.perf_counter()
    for k, (x, y) in enumerate(positions):
        chain.step(k, k * 0.01, {"x_meas": x, "y_meas": y})
    python = (time.perf_counter() - started) / len(positions) * 1e6
    started = time.perf_counter()
    for k, (x, y) in enumerate(positions):
        native.step_outputs(k, x, y)
    c = (time.perf_counter() - started) / len(positions) * 1e6
    return python, c


def main() -> None:
    from cosim.analysis.back_to_back import Comparison
    from cosim.native.build import cached_library
    from fmu_plant.build import cached_fmu

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="draws per set (default 1000)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    fmu, library = str(cached_fmu(2)), str(cached_library())
    print(f"{'set':<13} {'runs':>5} {'refused':>7} {'steps':>9} {'values':>11} {'runs differing':>14} {'time [s]':>8}")
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for kind in SETS:
            started = time.perf_counter()
            total, differing, refused = Comparison(), [], 0
            tasks = [(kind, i, fmu, library) for i in range(args.runs)]
            for index, comparison in pool.map(compare, tasks, chunksize=10):
                if comparison is None:
                    refused += 1
                    continue
                total.merge(comparison)
                if not comparison.equal:
                    differing.append(index)
            print(f"{kind:<13} {args.runs - refused:>5} {refused:>7} {total.steps:>9} {total.compared:>11} "
                  f"{len(differing):>14} {time.perf_counter() - started:>8.1f}", flush=True)
            for name, d in sorted(total.differences.items()):
                print(f"    {name}: {d.steps} steps, worst {d.worst:.3g}, first {d.example}")
            if differing:
                print(f"    differing runs: {differing[:20]}")
    python, c = step_costs(library)
    print(f"cost per step (heol_nominal): Python chain {python:.1f} us, C chain through ctypes {c:.2f} us")


if __name__ == "__main__":
    main()
