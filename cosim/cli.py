"""The `cosim` command.

Exit codes: 0 success, 1 a run or build failed, 2 bad input (scenario, arguments, files).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.resources
import sys
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from cosim.fmu import FmuError
from cosim.logfile import read_log
from cosim.master import ExecutionError
from cosim.metrics import tracking_summary
from cosim.scenario import ScenarioError, load
from cosim.system import run
from fmu_plant.build import DEFAULT_OUT, BuildError, build_fmus

DEFAULT_SCENARIO = "heol_track"
RUNS = Path("runs")


class UsageError(ValueError):
    """Bad input from the user: printed as one line, exit code 2."""


def bundled_scenarios() -> dict[str, Path]:
    """The scenarios shipped with the package, by name."""
    folder = importlib.resources.files("cosim.scenarios")
    return {Path(p.name).stem: Path(str(p)) for p in folder.iterdir() if p.name.endswith(".toml")}


def resolve_scenario(argument: str) -> Path:
    """A scenario file: the path as given, else the bundled scenario of that name."""
    path = Path(argument)
    if path.exists() or path.suffix == ".toml":
        return path
    bundled = bundled_scenarios()
    if argument in bundled:
        return bundled[argument]
    raise UsageError(f"{argument}: no such scenario file or bundled scenario (bundled: {', '.join(sorted(bundled))})")


def _print_variables(path: Path) -> None:
    md = read_model_description(str(path))
    print(f"{path}  (FMI {md.fmiVersion}, {md.coSimulation.modelIdentifier})")
    print(f"  {'name':<12} {'causality':<11} {'unit':<5} {'start':>6}  description")
    for v in md.modelVariables:
        start = "" if v.start is None else v.start
        print(f"  {v.name:<12} {v.causality:<11} {v.unit or '':<5} {start:>6}  {v.description or ''}")


def command_fmu(args) -> int:
    for path in build_fmus(args.out).values():
        _print_variables(path)
    return 0


def _progress(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def command_run(args) -> int:
    path = resolve_scenario(args.scenario)
    scenario, text = load(path)
    if args.fmi is not None:
        scenario = dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation, fmi_version=args.fmi))
    if args.fmu is not None and not args.fmu.is_file():
        raise UsageError(f"--fmu {args.fmu}: no such file")
    out = args.out or RUNS / f"{scenario.name}.mcap"
    result = run(scenario, text, out, fmu=args.fmu, progress=_progress)
    summary = tracking_summary(read_log(result.log_path))
    micros = result.controller_ns / 1000.0
    print(f"{'scenario':<16} {'FMI':>3} {'RMS err [m]':>11} {'max err [m]':>11} "
          f"{'ctrl median [us]':>16} {'ctrl p99 [us]':>13} {'wall [s]':>8}  log")
    print(f"{scenario.name:<16} {scenario.simulation.fmi_version:>3} {summary['rms_error_m']:>11.4f} "
          f"{summary['max_error_m']:>11.4f} {np.median(micros):>16.1f} {np.percentile(micros, 99):>13.1f} "
          f"{result.wall_s:>8.2f}  {result.log_path}")
    return 0


def parser() -> argparse.ArgumentParser:
    root = argparse.ArgumentParser(prog="cosim", description="Dubins car co-simulation (Join & Fliess, ICSC 2025)")
    commands = root.add_subparsers(dest="command", required=True)

    fmu = commands.add_parser("fmu", help="build the plant FMUs (FMI 2.0 and 3.0) and print their variables")
    fmu.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})")
    fmu.set_defaults(handler=command_fmu)

    run_ = commands.add_parser("run", help="run a scenario and write its MCAP log")
    run_.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                      help=f"scenario TOML file, or the name of a bundled one (default: {DEFAULT_SCENARIO})")
    run_.add_argument("--fmi", type=int, choices=(2, 3), help="FMI version of the plant FMU (default: the scenario's)")
    run_.add_argument("--out", type=Path, help="log file (default: runs/<scenario>.mcap)")
    run_.add_argument("--fmu", type=Path, help="use this plant FMU instead of the one built from the sources")
    run_.set_defaults(handler=command_run)
    return root


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.handler(args)
    except (ScenarioError, UsageError) as error:
        print(f"cosim: {error}", file=sys.stderr)
        return 2
    except (ExecutionError, FmuError, BuildError) as error:
        print(f"cosim: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
