"""The metrics table of `cosim run` and `cosim metrics`: one row per run.

By default it fits 100 columns (the columns marked `short`); `--wide` shows every column,
`--csv` and `--json` give every column under its machine name, for scripts. docs/metrics.md
says what each column means.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Column:
    key: str  # the machine name, in CSV and JSON
    header: str  # with its unit
    form: str  # format of a number
    short: bool  # in the default table


COLUMNS = [
    Column("scenario", "scenario", "{}", True),
    Column("fmi", "FMI", "{}", False),
    Column("result", "result", "{}", True),
    Column("collision", "collision", "{}", False),
    Column("rms_error_m", "RMS error [m]", "{:.3f}", True),
    Column("max_error_m", "max error [m]", "{:.3f}", True),
    Column("rms_error_tracking_m", "RMS tracking [m]", "{:.3f}", False),
    Column("rms_error_bypass_m", "RMS bypass [m]", "{:.3f}", False),
    Column("min_clearance_m", "clearance [m]", "{:.3f}", True),
    Column("time_in_danger_zone_s", "in zone [s]", "{:.2f}", False),
    Column("detour_m", "detour [m]", "{:.2f}", True),
    Column("final_tau_s", "time shift [s]", "{:+.2f}", False),
    Column("effort_u1_m2_per_s", "effort [m2/s]", "{:.1f}", False),
    Column("max_u1_m_per_s", "max speed [m/s]", "{:.2f}", False),
    Column("max_abs_u2_rad", "max heading [rad]", "{:.2f}", False),
    Column("max_abs_du2_rad_per_s", "max turn [rad/s]", "{:.1f}", False),
    Column("ctrl_median_us", "ctrl [us/step]", "{:.1f}", True),
    Column("ctrl_p99_us", "ctrl p99 [us]", "{:.1f}", False),
    Column("ctrl_max_us", "ctrl max [us]", "{:.1f}", False),
    Column("log", "log", "{}", False),
]
WIDTHS = {"result": 10}  # scenario: its longest name; the others: their header's width, at least 6
RESULTS = ("ok", "collision", "failed", "incomplete")


def result(metrics: dict, failed: bool, incomplete: bool) -> str:
    """The row's verdict: incomplete (the log ends before the stop time), failed (a block or the
    FMU failed, or the loop diverged), collision, or ok."""
    if incomplete:
        return "incomplete"
    if failed:
        return "failed"
    return "collision" if metrics["collision"] else "ok"


def timing(controller_ns) -> dict:
    """The controllers' wall time per step: median, p99 and max [us]."""
    import numpy as np

    micros = np.asarray(controller_ns) / 1000.0
    return {"ctrl_median_us": float(np.percentile(micros, 50)), "ctrl_p99_us": float(np.percentile(micros, 99)),
            "ctrl_max_us": float(np.max(micros))}


def row(scenario: str, fmi, metrics: dict, verdict: str, log: str, times: dict | None = None) -> dict:
    """One run's row: every column's value (None where there is none: no timing in a log)."""
    values = {"scenario": scenario, "fmi": fmi, "result": verdict, "log": log, **metrics, **(times or {})}
    return {c.key: values.get(c.key) for c in COLUMNS}


def _cell(column: Column, value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"  # no bypass, no obstacle, no timing
    if isinstance(value, bool):
        return "yes" if value else "no"
    return column.form.format(value)


class Table:
    """Prints rows as they come: text (the short columns, or all with wide), CSV, or JSON (at
    the end, one document). `names`: the scenarios of the rows to come (the first column's
    width); `timing`: whether rows have the controllers' timing (runs do, logs do not)."""

    def __init__(self, form: str, wide: bool, names, timing: bool):
        self.form = form
        wide = wide or form != "text"  # CSV and JSON: every column
        self.columns = [c for c in COLUMNS if (wide or c.short) and (timing or not c.key.startswith("ctrl_"))]
        if form == "text" and not wide:
            self.columns = [c for c in self.columns if c.key != "log"]
        self.widths = {c.key: WIDTHS.get(c.key, max(len(c.header), 6)) for c in self.columns}
        self.widths["scenario"] = max([8, *(len(n) for n in names)])
        self.rows: list[dict] = []

    def _line(self, cells) -> str:
        parts = [f"{cell:<{self.widths[c.key]}}" if c.key in ("scenario", "result") else
                 cell if c.key == "log" else f"{cell:>{self.widths[c.key]}}" for c, cell in zip(self.columns, cells)]
        return "  ".join(parts).rstrip()

    def header(self) -> None:
        if self.form == "text":
            print(self._line([c.header for c in self.columns]), flush=True)
        elif self.form == "csv":
            print(",".join(c.key for c in self.columns), flush=True)

    def add(self, row: dict) -> None:
        self.rows.append(row)
        if self.form == "text":
            print(self._line([_cell(c, row[c.key]) for c in self.columns]), flush=True)
        elif self.form == "csv":
            stream = io.StringIO()
            csv.writer(stream, lineterminator="").writerow(
                ["" if row[c.key] is None else repr(row[c.key]) if isinstance(row[c.key], float) else row[c.key]
                 for c in self.columns])
            print(stream.getvalue(), flush=True)

    def end(self) -> None:
        if self.form == "json":
            def plain(value):
                return None if isinstance(value, float) and not math.isfinite(value) else value

            keys = [c.key for c in self.columns]
            print(json.dumps([{k: plain(r[k]) for k in keys} for r in self.rows], indent=2))
