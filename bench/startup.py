"""Start-up cost of the command line: median wall time of 5 runs, each in a fresh subprocess,
of `cosim --help`, of `cosim run heol_nominal --out X` and of the import baseline
`python -c "import fmpy, mcap, numpy"`; the last line is `ratio <run / baseline>`.

    python bench/startup.py [--repeat N]

The plant FMU is built (or found in the cache) and the project's modules are byte-compiled
before timing, as they are after a first run on a user's machine (PYTHONDONTWRITEBYTECODE, set on
some machines, would otherwise make every run compile them again). The commands take turns, so
that a change in the machine's load touches all three alike.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


ROOT = Path(__file__).parent.parent


def _wall_s(command: list[str]) -> float:
    started = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - started


def _medians_s(commands: dict[str, list[str]], repeat: int) -> dict[str, float]:
    times = {label: [] for label in commands}
    for _ in range(repeat):
        for label, command in commands.items():
            times[label].append(_wall_s(command))
    return {label: statistics.median(values) for label, values in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per command (default 5)")
    args = parser.parse_args()
    cosim = [sys.executable, "-m", "cosim.cli"]
    folder = Path(tempfile.mkdtemp(prefix="dubins-startup-"))
    try:
        log = str(folder / "x.mcap")
        subprocess.run([*cosim, "run", "heol_nominal", "--out", log], check=True, capture_output=True)  # FMU cache
        packages = [str(ROOT / name) for name in ("cosim", "controllers", "fmu_plant")]
        subprocess.run([sys.executable, "-m", "compileall", "-q", *packages], check=True, capture_output=True)
        figures = _medians_s({
            "cosim --help": [*cosim, "--help"],
            "cosim run heol_nominal --out X": [*cosim, "run", "heol_nominal", "--out", log],
            "python -c 'import fmpy, mcap, numpy'": [sys.executable, "-c", "import fmpy, mcap, numpy"],
        }, args.repeat)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    for label, seconds in figures.items():
        print(f"{label:<40} {seconds:6.3f} s (median of {args.repeat})")
    baseline = figures["python -c 'import fmpy, mcap, numpy'"]
    print(f"ratio {figures['cosim run heol_nominal --out X'] / baseline:.2f}")


if __name__ == "__main__":
    main()
