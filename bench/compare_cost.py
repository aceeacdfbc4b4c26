"""Cost of comparing two 20 s logs: reading both and comparing every signal.

    python bench/compare_cost.py [NEW GOLDEN]

Default: a golden log with itself (logs/golden/heol_nominal.mcap).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from cosim.analysis.compare import compare
from cosim.log.logfile import read_log

ROOT = Path(__file__).parent.parent


def main() -> None:
    new, golden = (Path(a) for a in sys.argv[1:3]) if len(sys.argv) == 3 else (ROOT / "logs/golden/heol_nominal.mcap",) * 2
    timings = []
    for _ in range(5):
        start = time.perf_counter()
        report = compare(read_log(new), read_log(golden))
        timings.append(time.perf_counter() - start)
    read = min(timings)
    start = time.perf_counter()
    a, b = read_log(new), read_log(golden)
    loaded = time.perf_counter() - start
    start = time.perf_counter()
    compare(a, b)
    compared = time.perf_counter() - start
    signals = sum(len(fields) for fields in a.signals.values())
    print(f"{new.name} vs {golden.name}: {signals} signals, {sum(len(t) for t in a.log_times.values())} messages")
    print(f"read both logs {loaded * 1e3:.0f} ms, compare {compared * 1e3:.1f} ms, total (best of 5) {read * 1e3:.0f} ms")
    print(f"within tolerance: {report.ok}")


if __name__ == "__main__":
    main()
