"""Campaigns: reproducible tables on 1 or 2 local workers and on a Dask LocalCluster; kept logs."""

from __future__ import annotations

import json

import pytest

from conftest import SCENARIOS
from cosim.campaigns.campaign import Vary, read_table, run_scenario
from cosim.log.logfile import read_log
from cosim.analysis.metrics import compute
from cosim.analysis.replay import replay_full
from cosim.loop.scenario import load
from test_cli import cosim

ARGS = ["--runs", "6", "--seed", "7", "--vary", "obstacles.0.radius_m=0.8:1.2", "--vary", "avoidance.margin_m=0.4:0.6",
        "--keep-worst", "2", "--quiet"]


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory, fmus):
    """The same campaign on 1 and 2 local workers, on a 2-worker Dask LocalCluster given by its
    scheduler address, and with `--dask local`."""
    from dask.distributed import LocalCluster

    folder = tmp_path_factory.mktemp("campaigns")
    outs = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        engines = (("one", ["--workers", "1"]), ("two", ["--workers", "2"]),
                   ("dask", ["--workers", "1", "--dask", cluster.scheduler_address]),  # the cluster says 2
                   ("dask-local", ["--workers", "2", "--dask", "local"]))
        for label, engine in engines:
            outs[label] = folder / label
            result = cosim("campaign", SCENARIOS / "heol_perturbed.toml", *ARGS, *engine, "--out", outs[label])
            assert result.returncode == 0, result.stderr[-2000:]
    return outs


def test_the_same_table_with_1_worker_2_workers_and_dask(campaigns):
    tables = {label: (out / "runs.csv").read_text() for label, out in campaigns.items()}
    assert tables["one"] == tables["two"] == tables["dask"] == tables["dask-local"]
    summary = json.loads((campaigns["dask"] / "summary.json").read_text())
    assert summary["where"].startswith("dask tcp://127.0.0.1:") and summary["engine"] == "native"
    assert summary["workers"] == 2  # the cluster's own count, not --workers
    rows = read_table(campaigns["one"] / "runs.csv")
    assert [int(r["run"]) for r in rows] == list(range(6))
    assert len({r["noise.seed"] for r in rows}) == 6  # each run its own seeds
    assert all(0.8 <= float(r["obstacles.0.radius_m"]) <= 1.2 for r in rows)


def test_the_kept_logs_are_the_failed_and_worst_runs_and_replay_to_the_same_metrics(campaigns):
    out = campaigns["one"]
    rows = read_table(out / "runs.csv")
    summary = json.loads((out / "summary.json").read_text())
    worst = sorted(rows, key=lambda r: float(r["min_clearance_m"]))[:2]
    failed = [r for r in rows if r["collision"] == "True"]
    expected = sorted({int(r["run"]) for r in worst + failed})
    assert summary["kept_logs"] == [f"logs/run-{i:05d}.mcap" for i in expected]
    assert sorted(p.name for p in (out / "logs").iterdir()) == [f"run-{i:05d}.mcap" for i in expected]
    for index in expected:
        kept = out / "logs" / f"run-{index:05d}.mcap"
        replayed = replay_full(read_log(kept), out / f"replayed-{index}.mcap")
        row = next(r for r in rows if int(r["run"]) == index)
        for path in (kept, replayed):
            for key, value in compute(read_log(path)).as_dict().items():
                assert row[key] == (repr(value) if isinstance(value, float) else str(value)), key
    assert summary["runs"] == 6 and 0.0 <= summary["success_rate"] <= 1.0
    assert summary["worst_clearance_m"] == min(float(r["min_clearance_m"]) for r in rows)


def test_run_values_depend_on_the_campaign_seed_and_index_only():
    base, _ = load(SCENARIOS / "heol_perturbed.toml")
    varies = [Vary.parse("obstacles.0.center_m.1=-0.5:0.5")]
    a, drawn_a = run_scenario(base, 3, 11, varies)
    b, drawn_b = run_scenario(base, 3, 11, varies)
    c, drawn_c = run_scenario(base, 3, 12, varies)
    assert a == b and drawn_a == drawn_b and drawn_a != drawn_c
    assert a.obstacles[0].center_m[1] == drawn_a["obstacles.0.center_m.1"]
    assert a.disturbance.seed == drawn_a["disturbance.seed"] and a.noise.seed == drawn_a["noise.seed"]


@pytest.mark.parametrize("arguments, message", [
    (["--vary", "avoidance.margin_m=0.6:0.4"], "LOW <= HIGH"),
    (["--vary", "obstacles.3.radius_m=1:2"], "obstacles.3 does not exist"),
    (["--vary", "avoidance.margin_m=-2:-1"], "must be >= 0"),
    (["--runs", "0"], "--runs 0"),
])
def test_bad_campaign_arguments_are_one_line_errors(tmp_path, arguments, message):
    result = cosim("campaign", SCENARIOS / "heol_perturbed.toml", *arguments, "--out", tmp_path / "c")
    assert result.returncode == 2 and message in result.stderr and "Traceback" not in result.stderr


FAILING = ["--runs", "8", "--seed", "3", "--vary", "avoidance.margin_m=-0.2:0.6", "--vary", "disturbance.amplitude=0:6",
           "--keep-worst", "0", "--quiet"]


@pytest.fixture(scope="module")
def failing_campaigns(tmp_path_factory, fmus):
    """A campaign in which some drawn margins are invalid and some drawn winds make the loop
    diverge, on 1 and 2 local workers and on a Dask LocalCluster."""
    folder = tmp_path_factory.mktemp("failing")
    results = {}
    for label, engine in (("one", ["--workers", "1"]), ("two", ["--workers", "2"]),
                          ("dask", ["--workers", "2", "--dask", "local"])):
        out = folder / label
        results[label] = (out, cosim("campaign", SCENARIOS / "heol_perturbed.toml", *FAILING, *engine, "--out", out))
    return results


def test_a_campaign_survives_invalid_and_failing_runs(failing_campaigns):
    tables = {label: (out / "runs.csv").read_text() for label, (out, _) in failing_campaigns.items()}
    assert tables["one"] == tables["two"] == tables["dask"]
    for label, (out, result) in failing_campaigns.items():
        assert result.returncode == 1, (label, result.stderr[-2000:])
        assert "Traceback" not in result.stderr
        rows = read_table(out / "runs.csv")
        assert [int(r["run"]) for r in rows] == list(range(8))
        invalid = [r for r in rows if "must be >= 0" in r["error"]]
        diverged = [r for r in rows if "diverged" in r["error"]]
        assert invalid and diverged and any(not r["error"] for r in rows)
        summary = json.loads((out / "summary.json").read_text())
        assert summary["failed"] == len(invalid) + len(diverged) and summary["runs"] == 8
        for row in diverged:  # its log is kept, finished, with the error
            log = read_log(out / "logs" / f"run-{int(row['run']):05d}.mcap")
            assert "diverged" in log.metadata["error"]["message"]
        assert f"run {invalid[0]['run']} failed: ScenarioError" in result.stderr


def _dies_on_run_3(plan, index, base=None):
    """A campaign run that kills its worker process when it is run 3 (test stand-in)."""
    import os

    if index == 3:
        os._exit(1)
    return {"run": index, "error": ""}, {"median": 1.0, "mean": 1.0, "loop_s": 0.0}


@pytest.mark.parametrize("chunk", [1, 4])
def test_a_worker_that_dies_takes_only_its_own_run_with_it(monkeypatch, chunk):
    from cosim.campaigns import campaign

    monkeypatch.setattr(campaign, "run_one", _dies_on_run_3)  # the forked workers inherit it
    monkeypatch.setattr(campaign, "from_dict", lambda data: None)
    results = list(campaign.run_local(campaign.Plan({}, 0), range(10), 2, chunk))
    assert [row["run"] for row, _ in results] == list(range(10))
    assert [i for i, (row, _) in enumerate(results) if row["error"]] == [3]
    assert "worker process died" in results[3][0]["error"]
