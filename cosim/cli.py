"""The `cosim` command."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fmpy import read_model_description

from fmu_plant.build import DEFAULT_OUT, BuildError, build_fmus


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


def parser() -> argparse.ArgumentParser:
    root = argparse.ArgumentParser(prog="cosim", description="Dubins car co-simulation (Join & Fliess, ICSC 2025)")
    commands = root.add_subparsers(dest="command", required=True)
    fmu = commands.add_parser("fmu", help="build the plant FMUs (FMI 2.0 and 3.0) and print their variables")
    fmu.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})")
    fmu.set_defaults(handler=command_fmu)
    return root


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.handler(args)
    except BuildError as error:
        print(f"cosim: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
