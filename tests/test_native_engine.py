"""The native engine of campaigns (the closed loop compiled: cosim/native/closed_loop.c) against
the master, and the campaign's exact verdicts (cosim/campaigns/bounds.py)."""

from __future__ import annotations

import csv
import json
import math

import mpmath
import numpy as np
import pytest

from conftest import SCENARIOS
from cosim.campaigns import campaign
from cosim.campaigns.bounds import binomial_cdf, collision_upper_bound, runs_for_bound
from cosim.loop.scenario import load, to_dict
from test_cli import cosim

VARY = {
    "heol": ("heol_perturbed", ["obstacles.0.center_m.1=-1.5:1.5", "obstacles.0.radius_m=0.5:1.5",
                                "avoidance.sensing_range_m=2:5", "start.y_m=-1:1"]),
    "mfpc": ("mfpc_perturbed", ["obstacles.0.center_m.1=-1.5:1.5", "obstacles.0.radius_m=0.5:1.5",
                                "avoidance.margin_m=0.3:0.7", "controller.horizon_s=0.5:1.5"]),
    "pure_pursuit": ("heol_perturbed", ["obstacles.0.center_m.0=6:14", "controller.lookahead_s=0.3:0.8"]),
}


def _rows(scenario_name: str, varies: list[str], engine: str, fmu, runs: int, schedule: str | None = None,
          kind: str | None = None) -> list[dict]:
    base, _ = load(SCENARIOS / f"{scenario_name}.toml")
    data = campaign.plain(to_dict(base))
    if kind == "pure_pursuit":
        data["controller"] = {"kind": "pure_pursuit"}
    if schedule is not None:
        data["simulation"]["schedule"] = schedule
    plan = campaign.Plan(data, 11, tuple(campaign.Vary.parse(v) for v in varies), engine, str(fmu))
    return [row for row, _ in campaign.run_local(plan, range(runs), 1)]


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


@pytest.mark.parametrize("kind", list(VARY))
def test_the_engines_give_the_same_rows_on_a_varied_campaign(kind, fmus):
    """40 runs of a varied campaign per controller kind: every metric of every row the same under
    both engines to 1e-9 (relative), and the same collision verdicts (measured: equal to the bit)."""
    name, varies = VARY[kind]
    master = _rows(name, varies, "master", fmus[2], 40, kind=kind)
    native = _rows(name, varies, "native", fmus[2], 40, kind=kind)
    assert [r["collision"] for r in native] == [r["collision"] for r in master]
    for a, b in zip(native, master):
        different = [key for key in b if key != "error" and not _same(a[key], b[key])]
        assert not different, (a["run"], {k: (a[k], b[k]) for k in different})
        assert bool(a["error"]) == bool(b["error"]), (a["error"], b["error"])


def test_the_native_engine_runs_the_jacobi_schedule_as_the_master(fmus):
    name, varies = VARY["mfpc"]
    master = _rows(name, varies, "master", fmus[2], 12, schedule="jacobi")
    native = _rows(name, varies, "native", fmus[2], 12, schedule="jacobi")
    gauss = _rows(name, varies, "native", fmus[2], 12)
    assert all(_same(a[k], b[k]) for a, b in zip(native, master) for k in b if k != "error")
    assert any(a["rms_error_m"] != b["rms_error_m"] for a, b in zip(native, gauss))  # the schedules differ


def test_a_diverging_run_fails_alike_in_both_engines(fmus):
    rows = {engine: _rows("heol_perturbed", ["disturbance.amplitude=5:6"], engine, fmus[2], 3)
            for engine in campaign.ENGINES}
    for native, master in zip(rows["native"], rows["master"]):
        assert "diverged" in native["error"] and "diverged" in master["error"]
        assert math.isnan(native["rms_error_m"]) and math.isnan(master["rms_error_m"])


# -- the bound -------------------------------------------------------------------------------


@pytest.mark.parametrize("runs", [1, 10, 299, 13_000, 100_000])
def test_the_bound_with_no_collision_is_the_closed_form(runs):
    assert collision_upper_bound(0, runs) == pytest.approx(1.0 - 0.05 ** (1.0 / runs), rel=1e-12)


@pytest.mark.parametrize("runs", [2, 50, 1000])
def test_the_bound_with_all_but_one_collided_is_the_closed_form(runs):
    """k = n - 1: P(X <= n - 1) = 1 - p^n = 0.05 at the bound, p = 0.95^(1/n)."""
    assert collision_upper_bound(runs - 1, runs) == pytest.approx(0.95 ** (1.0 / runs), rel=1e-12)
    assert collision_upper_bound(runs, runs) == 1.0


@pytest.mark.parametrize("k, n", [(1, 100), (3, 2000), (17, 600), (50, 1000), (2, 100_000)])
def test_the_bound_is_the_beta_quantile(k, n):
    """The 0.95 quantile of Beta(k + 1, n - k), checked with mpmath's incomplete beta at 40 digits."""
    bound = collision_upper_bound(k, n)
    with mpmath.workdps(40):
        assert float(mpmath.betainc(k + 1, n - k, 0, bound, regularized=True)) == pytest.approx(0.95, abs=1e-12)
    assert binomial_cdf(k, n, bound) == pytest.approx(0.05, rel=1e-10)
    assert collision_upper_bound(k, n + 1) < bound < collision_upper_bound(k + 1, n)  # monotone


def test_the_runs_a_bound_needs():
    assert runs_for_bound(0, 0.01) == 299  # 1 - 0.05^(1/n) < 0.01 for n > 298.07
    assert collision_upper_bound(0, 298) >= 0.01 > collision_upper_bound(0, 299)
    n = runs_for_bound(3, 1e-3)
    assert collision_upper_bound(3, n - 1) >= 1e-3 > collision_upper_bound(3, n)
    with pytest.raises(ValueError):
        runs_for_bound(0, 0.0)


# -- the command -----------------------------------------------------------------------------


def test_until_bound_stops_at_the_299th_collision_free_run(tmp_path, fmus):
    out = tmp_path / "c"
    result = cosim("campaign", "heol_track", "--runs", "2000", "--until-bound", "0.01", "--workers", "2",
                   "--keep-worst", "0", "--out", out)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 299 and summary["collisions"] == 0
    assert summary["collision_upper_bound_95"] < 0.01 and "fell below 0.01 after 299 runs" in summary["ended"]
    assert "collision probability <= 0.00997 (95 %), 0 collisions in 299 completed runs" in result.stdout
    with open(out / "runs.csv") as stream:
        assert [int(r["run"]) for r in csv.DictReader(stream)] == list(range(299))
    assert "runs/s" in result.stderr and "bound" in result.stderr  # the progress bar says both


def test_a_capped_campaign_says_the_cap_ended_it(tmp_path, fmus):
    out = tmp_path / "c"
    result = cosim("campaign", "heol_track", "--runs", "120", "--until-bound", "0.01", "--quiet", "--out", out)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 120 and summary["ended"] == "--runs 120 reached before the bound fell below 0.01"


def test_the_bound_of_a_600_run_campaign_recomputed_from_its_table(tmp_path, fmus):
    """A campaign with collisions (obstacles placed on the path, sensed late) and failed runs:
    the bound in summary.json is mpmath's Beta quantile over the completed rows of runs.csv."""
    out = tmp_path / "c"
    result = cosim("campaign", "mfpc_perturbed", "--runs", "600", "--workers", "2", "--quiet", "--keep-worst", "0",
                   "--vary", "avoidance.sensing_range_m=0.2:1.5", "--vary", "obstacles.0.radius_m=0.5:2.5",
                   "--vary", "avoidance.margin_m=-0.05:0.5", "--out", out)
    assert result.returncode == 1, result.stderr  # some drawn margins are invalid: failed rows
    with open(out / "runs.csv") as stream:
        rows = list(csv.DictReader(stream))
    completed = [r for r in rows if not r["error"]]
    k, n = sum(r["collision"] == "True" for r in completed), len(completed)
    assert 0 < k < n < 600
    with mpmath.workdps(40):
        expected = mpmath.findroot(lambda p: mpmath.betainc(k + 1, n - k, 0, p, regularized=True) - 0.95,
                                   (mpmath.mpf(k) / n, mpmath.mpf(1)), solver="bisect", tol=1e-30)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == k and summary["completed"] == n and summary["failed"] == 600 - n
    assert summary["collision_upper_bound_95"] == pytest.approx(float(expected), rel=1e-9)
    assert f"{k} collisions in {n} completed runs ({600 - n} failed runs not counted)" in result.stdout


def test_where_the_native_engine_does_not_apply_the_campaign_says_so(tmp_path, fmus):
    scenario = tmp_path / "short.toml"
    scenario.write_text((SCENARIOS / "heol_track.toml").read_text().replace("stop_time_s = 20.0", "stop_time_s = 1.0"))
    result = cosim("campaign", scenario, "--runs", "2", "--quiet", "--fmu", fmus[2], "--out", tmp_path / "a")
    assert result.returncode == 0, result.stderr
    assert "campaign: the native engine runs the bundled plant's model, not another FMU (--fmu): the runs go " \
           "on the master" in result.stderr
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["engine"] == "master"
    refused = cosim("campaign", scenario, "--runs", "2", "--engine", "native", "--fmu", fmus[2], "--out", tmp_path / "b")
    assert refused.returncode == 2 and "--engine native: the native engine runs the bundled plant" in refused.stderr


def test_a_terminated_campaign_keeps_the_rows_it_finished(tmp_path, fmus):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "c"
    process = subprocess.Popen([sys.executable, "-m", "cosim.cli", "campaign", "heol_perturbed", "--runs", "100000",
                                "--workers", "2", "--quiet", "--out", str(out)], env=os.environ.copy(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "runs.csv").exists() or (out / "runs.csv").stat().st_size < 20_000:
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 143 and stderr.strip().endswith("cosim: terminated (SIGTERM)")
    with open(out / "runs.csv") as stream:
        runs = [int(r["run"]) for r in csv.DictReader(stream)]
    assert runs == list(range(len(runs))) and len(runs) > 10  # what was done is kept, in order
    assert not np.isnan(float(next(csv.DictReader(open(out / "runs.csv")))["rms_error_m"]))
    summary = json.loads((out / "summary.json").read_text())  # and summed up, with its bound
    assert summary["runs"] == summary["completed"] == len(runs)
    assert summary["ended"] == f"terminated after {len(runs)} runs" and summary["kept_logs"] == []
    assert summary["collision_upper_bound_95"] == pytest.approx(1.0 - 0.05 ** (1.0 / len(runs)), rel=1e-12)
