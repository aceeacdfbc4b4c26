"""Open-loop runs of the plant FMU for the tests: inputs as functions of the step index."""

from __future__ import annotations

import math

from cosim.fmi.fmu import Fmu

OUTPUTS = ("x", "y", "x_meas", "y_meas", "p")
TS = 0.01


def inputs(j: int) -> tuple[float, float]:
    """Varying commands (u1 [m/s], u2 [rad]) held over [j Ts, (j+1) Ts)."""
    return 1.0 + 0.5 * math.sin(0.05 * j), 1.2 * math.sin(0.013 * j) + 0.3 * math.cos(0.2 * j)


def run(path, n_windows: int, substeps=(TS,), parameters=None, fmu=None):
    """Step n_windows windows of Ts, each split into `substeps` (summing to Ts).

    Returns the outputs at each window boundary j Ts, j = 0..n_windows, as a list of dicts.
    """
    own = fmu is None
    fmu = fmu or Fmu(path)
    try:
        if own:
            fmu.initialize(0.0, parameters or {})
        vrs = fmu.value_references(OUTPUTS)
        records = [dict(zip(OUTPUTS, fmu.get_real(vrs)))]
        for j in range(n_windows):
            fmu.set_real(fmu.value_references(("u1", "u2")), inputs(j))
            t = j * TS
            for h in substeps:
                fmu.do_step(t, h)
                t += h
            records.append(dict(zip(OUTPUTS, fmu.get_real(vrs))))
        return records
    finally:
        if own:
            fmu.free()
