"""The plant FMU's semantics: exact step, step-size independence, generators, instances, state."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cosim.fmi.fmu import Fmu
from plant_runs import OUTPUTS, TS, inputs, run

P_ON = {"p_amplitude": 0.5, "p_hold": 0.37, "p_seed": 11}


def test_open_loop_follows_the_exact_recurrence(fmu_path):
    """p off: x+ = x + h u1 cos u2, y+ = y + h u1 sin u2, to 1e-12."""
    n = 2000
    records = run(fmu_path, n, parameters={"x0": 1.5, "y0": -2.0})
    x, y = 1.5, -2.0
    worst = 0.0
    for j in range(n):
        u1, u2 = inputs(j)
        x, y = x + TS * u1 * math.cos(u2), y + TS * u1 * math.sin(u2)
        worst = max(worst, abs(records[j + 1]["x"] - x), abs(records[j + 1]["y"] - y))
    assert worst < 1e-12
    assert records[0]["x"] == 1.5 and records[0]["y"] == -2.0
    assert all(r["p"] == 0.0 for r in records)


@pytest.mark.parametrize(
    "substeps",
    [(0.001,) * 10, (0.003, 0.0045, 0.0025), (0.0001, 0.0099)],
    ids=["h=0.001", "uneven", "tiny-then-large"],
)
def test_results_do_not_depend_on_the_step_size(fmu_path, substeps):
    """With p on and switching inside steps, finer or uneven steps agree at common times."""
    n = 2000
    coarse = run(fmu_path, n, parameters=P_ON)
    fine = run(fmu_path, n, substeps=substeps, parameters=P_ON)
    worst = max(abs(a[k] - b[k]) for a, b in zip(coarse, fine) for k in ("x", "y"))
    assert worst < 1e-12
    # the mismatch did act: the run differs from one without it
    off = run(fmu_path, n, parameters={**P_ON, "p_amplitude": 0.0})
    assert max(abs(a["y"] - b["y"]) for a, b in zip(off, coarse)) > 0.05


def _splitmix64(state: int, n: int) -> int:
    """The n-th SplitMix64 output from `state`, as documented in model.c."""
    mask = (1 << 64) - 1
    z = (state + (n + 1) * 0x9E3779B97F4A7C15) & mask
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
    return z ^ (z >> 31)


def _documented_p(seed: int, amplitude: float, k: int) -> float:
    state = (1 << 32) | (seed & 0xFFFFFFFF)
    return amplitude * (2.0 * ((_splitmix64(state, k) >> 11) * 2.0**-53) - 1.0)


def test_p_is_the_documented_generator_held_per_interval(fmu_path):
    """p switches at start + k p_hold only, stays in [-a, a] and equals the documented draw."""
    hold, a, seed = 0.37, 0.5, -123
    records = run(fmu_path, 2000, parameters={"p_amplitude": a, "p_hold": hold, "p_seed": seed})
    p = np.array([r["p"] for r in records[:-1]])  # p in force during step j
    k = np.floor(np.arange(len(p)) * TS / hold + 1e-9).astype(int)
    expected = np.array([_documented_p(seed, a, int(i)) for i in k])
    assert np.array_equal(p, expected)
    assert np.all(np.abs(p) <= a)
    changes = np.flatnonzero(np.diff(p)) + 1
    assert np.array_equal(changes, np.flatnonzero(np.diff(k)) + 1)


def test_p_looks_uniform(fmu_path):
    """Kolmogorov-Smirnov distance of 2000 draws to U[-a, a] below the 1 % critical value."""
    a = 0.5
    records = run(fmu_path, 2000, parameters={"p_amplitude": a, "p_hold": TS, "p_seed": 5})
    p = np.sort([r["p"] for r in records[:-1]])
    n = len(p)
    cdf = (p + a) / (2 * a)
    ks = max(np.max(np.arange(1, n + 1) / n - cdf), np.max(cdf - np.arange(n) / n))
    assert ks < 1.63 / math.sqrt(n)
    assert len(np.unique(p)) > 1990


def test_noise_has_the_set_standard_deviation(fmu_path):
    std = 0.1
    records = run(fmu_path, 4000, parameters={"noise_std": std, "noise_seed": 9})
    ex = np.array([r["x_meas"] - r["x"] for r in records])
    ey = np.array([r["y_meas"] - r["y"] for r in records])
    n = len(ex)
    for e in (ex, ey):
        assert abs(e.mean()) < 4 * std / math.sqrt(n)
        assert abs(e.std() / std - 1.0) < 0.05
    assert abs(np.corrcoef(ex, ey)[0, 1]) < 4 / math.sqrt(n)
    assert abs(np.corrcoef(ex[1:], ex[:-1])[0, 1]) < 4 / math.sqrt(n)


def test_noise_off_means_measured_equals_true(fmu_path):
    records = run(fmu_path, 50, parameters=P_ON)
    assert all(r["x_meas"] == r["x"] and r["y_meas"] == r["y"] for r in records)


NOISY = {**P_ON, "noise_std": 0.1, "noise_seed": 4}


def test_two_instances_with_one_seed_agree_and_other_seeds_differ(fmu_path):
    with Fmu(fmu_path, "a") as a, Fmu(fmu_path, "b") as b, Fmu(fmu_path, "c") as c:
        a.initialize(0.0, NOISY)
        b.initialize(0.0, NOISY)
        c.initialize(0.0, {**NOISY, "p_seed": 12, "noise_seed": 5})
        vrs = a.value_references(OUTPUTS)
        for j in range(500):  # interleaved, so that any shared state would show
            for fmu in (a, b, c):
                fmu.set_real(a.value_references(("u1", "u2")), inputs(j))
                fmu.do_step(j * TS, TS)
            assert a.get_real(vrs) == b.get_real(vrs)
        assert a.get_real(vrs) != c.get_real(vrs)
        assert a.get("p") != c.get("p")


def _run_between(fmu, first: int, last: int):
    return run(None, last - first, fmu=_Offset(fmu, first))


class _Offset:
    """An Fmu seen from window `first` on, so that run() continues where it stopped."""

    def __init__(self, fmu, first):
        self.fmu, self.first = fmu, first

    def __getattr__(self, name):
        return getattr(self.fmu, name)

    def set_real(self, vrs, values):
        self.fmu.set_real(vrs, values)

    def do_step(self, t, h):
        self.fmu.do_step(t + self.first * TS, h)


def test_state_saved_at_5s_restores_and_reruns_identically(fmu_path):
    with Fmu(fmu_path) as fmu:
        fmu.initialize(0.0, NOISY)
        run(None, 500, fmu=fmu)
        state = fmu.get_state()
        first = _run_between(fmu, 500, 1000)
        fmu.set_state(state)
        again = _run_between(fmu, 500, 1000)
        fmu.free_state(state)
    assert first == again
    assert first[0] != first[-1]


def test_reset_starts_over(fmu_path):
    with Fmu(fmu_path) as fmu:
        fmu.initialize(0.0, NOISY)
        first = run(None, 300, fmu=fmu)
        fmu.reset()
        fmu.initialize(0.0, NOISY)
        again = run(None, 300, fmu=fmu)
    assert first == again


def test_serialized_state_restores_in_a_fresh_process(fmu_path, tmp_path):
    with Fmu(fmu_path) as fmu:
        fmu.initialize(0.0, NOISY)
        run(None, 500, fmu=fmu)
        state = fmu.get_state()
        blob = fmu.serialize_state(state)
        fmu.free_state(state)
        expected = _run_between(fmu, 500, 1000)
    assert blob[:4] == b"DUBS" and int.from_bytes(blob[4:8], "little") == 2
    (tmp_path / "state.bin").write_bytes(blob)
    script = textwrap.dedent(
        f"""
        import json, sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from cosim.fmi.fmu import Fmu
        from test_fmu_semantics import _run_between
        with Fmu({str(fmu_path)!r}) as fmu:
            fmu.initialize(0.0, {{}})
            state = fmu.deserialize_state(open({str(tmp_path / 'state.bin')!r}, 'rb').read())
            fmu.set_state(state)
            fmu.free_state(state)
            print(json.dumps(_run_between(fmu, 500, 1000)))
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert json.loads(result.stdout) == expected
