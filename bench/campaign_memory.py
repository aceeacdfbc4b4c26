"""Peak memory of campaigns of growing size (`cosim campaign heol_perturbed`, native engine, 2
workers, rows streamed to runs.csv): a campaign keeps counts and a few numbers per run, not its
rows, so its peak memory stays flat with the number of runs.

    python bench/campaign_memory.py [--runs N ...]      # default: 1000 10000 100000

Each campaign runs in a process of its own; its peak resident memory is that process's
(ru_maxrss of the campaign's own process, read by a small wrapper), and the largest of its
workers' is printed beside it.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

WRAPPER = """
import resource, sys
from cosim.cli import main
code = main(sys.argv[1:])
own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
workers = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(f"PEAK {own} {workers}", file=sys.stderr)
sys.exit(code)
"""


def campaign_peak(runs: int, folder: str) -> tuple[float, float, float]:
    """(seconds, peak MiB of the campaign's process, peak MiB of its largest worker)."""
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", WRAPPER, "campaign", "heol_perturbed", "--runs", str(runs),
                           "--workers", "2", "--quiet", "--keep-worst", "0", "--out", os.path.join(folder, str(runs))],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(done.stderr)
    own, workers = (int(v) for v in done.stderr.strip().splitlines()[-1].split()[1:])
    return time.perf_counter() - started, own / 1024, workers / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, nargs="+", default=[1000, 10_000, 100_000])
    args = parser.parse_args()
    print(f"{'runs':>8} {'time [s]':>9} {'runs/s':>7} {'campaign peak [MiB]':>20} {'worker peak [MiB]':>18}")
    with tempfile.TemporaryDirectory() as folder:
        for runs in args.runs:
            seconds, own, worker = campaign_peak(runs, folder)
            print(f"{runs:>8} {seconds:>9.1f} {runs / seconds:>7.0f} {own:>20.1f} {worker:>18.1f}", flush=True)


if __name__ == "__main__":
    main()
