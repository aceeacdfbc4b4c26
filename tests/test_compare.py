"""`cosim compare`, `cosim recover`, and truncated logs."""

from __future__ import annotations

import json

import pytest
from mcap.reader import make_reader

from conftest import GOLDEN
from cosim.analysis.compare import compare, parse_tolerances
from cosim.log.logfile import LogError, read_log, recover, salvage
from log_edits import copy_log
from test_cli import cosim

GOLDEN_LOG = GOLDEN / "heol_nominal.mcap"
K, TOPIC, FIELD = 731, "/controller", "u2"  # the sample that the tests change


def _nudged(tmp_path, by: float):
    target = tmp_path / "nudged.mcap"

    def edit(topic, index, message):
        if topic == TOPIC and index == K:
            message[FIELD] += by
        return message

    copy_log(GOLDEN_LOG, target, edit)
    return target


def test_a_change_of_ten_times_the_tolerance_is_the_first_divergence(tmp_path):
    golden = read_log(GOLDEN_LOG)
    value = golden[TOPIC][FIELD][K]
    tolerance = 1e-9 + 1e-9 * abs(value)
    report = compare(read_log(_nudged(tmp_path, 10 * tolerance)), golden)
    assert not report.ok and report.structure == []
    d = report.first_divergence
    assert d.signal == f"{TOPIC}.{FIELD}" and d.time_s == pytest.approx(K * 0.01)
    assert d.golden == value and d.new == pytest.approx(value + 10 * tolerance, rel=0, abs=tolerance / 100)
    assert d.tolerance == pytest.approx(tolerance)
    assert [s.signal for s in report.signals if not s.ok] == [f"{TOPIC}.{FIELD}"]


def test_a_change_inside_the_tolerance_passes(tmp_path):
    golden = read_log(GOLDEN_LOG)
    value = golden[TOPIC][FIELD][K]
    assert compare(read_log(_nudged(tmp_path, 0.5e-9 * (1 + abs(value)))), golden).ok


def test_a_per_signal_tolerance_overrides_the_default(tmp_path):
    nudged = read_log(_nudged(tmp_path, 1e-4))
    assert not compare(nudged, read_log(GOLDEN_LOG)).ok
    assert compare(nudged, read_log(GOLDEN_LOG), tolerances=parse_tolerances(["controller.u2=2e-4"])).ok


@pytest.mark.parametrize("edit, drop, expected", [
    (None, ("/sensor",), "channel /sensor is missing"),
    (lambda topic, i, m: {k: v for k, v in m.items() if not (topic == "/planner" and k == "tau")}, (),
     "field /planner.tau is missing"),
    (lambda topic, i, m: {**m, "extra": 1.0} if topic == "/plant" else m, (), "field /plant.extra is extra"),
    (lambda topic, i, m: None if topic == "/controller" and i == 1500 else m, (), "channel /controller has 2000 messages"),
])
def test_structural_differences_are_reported_as_such(tmp_path, edit, drop, expected):
    target = tmp_path / "edited.mcap"
    copy_log(GOLDEN_LOG, target, edit, drop_topics=drop)
    report = compare(read_log(target), read_log(GOLDEN_LOG))
    assert not report.ok and any(expected in line for line in report.structure), report.structure
    assert report.first_divergence is None  # not reported as a value error


def test_cli_exit_codes_and_json(tmp_path):
    same = cosim("compare", GOLDEN_LOG, GOLDEN_LOG)
    assert same.returncode == 0 and "within tolerance" in same.stdout
    nudged = _nudged(tmp_path, 1e-3)
    different = cosim("compare", nudged, GOLDEN_LOG, "--json")
    assert different.returncode == 1
    report = json.loads(different.stdout)
    assert report["ok"] is False and report["first_divergence"]["signal"] == "/controller.u2"
    assert cosim("compare", nudged, GOLDEN_LOG, "--tol", "/controller.u2=0.01").returncode == 0
    bad = cosim("compare", nudged, GOLDEN_LOG, "--tol", "u2=abc")
    assert bad.returncode == 2 and "topic.field=TOLERANCE" in bad.stderr
    missing = cosim("compare", tmp_path / "none.mcap", GOLDEN_LOG)
    assert missing.returncode == 2 and "cannot be read" in missing.stderr


def _indexed_messages(path):
    with open(path, "rb") as stream:
        return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(stream).iter_messages(log_time_order=False)]


@pytest.mark.parametrize("fraction", [0.05, 0.3, 0.61, 0.97, 0.999])
def test_recover_keeps_every_complete_message_of_a_truncated_file(tmp_path, fraction):
    data = GOLDEN_LOG.read_bytes()
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(LogError, match="cosim recover"):
        read_log(broken)
    complete = [r for r in salvage(broken)[0] if type(r).__name__ == "Message"]
    out = tmp_path / "recovered.mcap"
    assert recover(broken, out).messages == len(complete)
    recovered = _indexed_messages(out)
    assert [(t, d) for _, t, d in recovered] == [(m.log_time, m.data) for m in complete]
    assert len(recovered) >= 4 * 2001 * fraction - 4 * 101  # at most the chunk being written is lost
    assert {"scenario", "versions", "fmu"} <= set(read_log(out).metadata)


def test_compare_and_replay_on_a_truncated_file_say_so_in_one_line(tmp_path):
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(GOLDEN_LOG.read_bytes()[:100_000])
    for command in (("compare", broken, GOLDEN_LOG), ("replay", broken)):
        result = cosim(*command)
        assert result.returncode == 2 and result.stderr.count("\n") == 1
        assert "truncated" in result.stderr and "cosim recover" in result.stderr
    result = cosim("recover", broken, tmp_path / "fixed.mcap")
    assert result.returncode == 0 and "messages recovered" in result.stdout
    assert "the run ends at t = " in result.stdout and "cut while writing" in result.stdout  # not damage
    assert "skipped" not in result.stdout
    metrics = cosim("metrics", tmp_path / "fixed.mcap")  # a row, marked incomplete, and exit 1
    assert metrics.returncode == 1 and " incomplete " in metrics.stdout
    assert "INCOMPLETE: the log ends at t = " in metrics.stderr and "of 20 s" in metrics.stderr
    for command in (("compare", tmp_path / "fixed.mcap", tmp_path / "fixed.mcap"),
                    ("replay", tmp_path / "fixed.mcap", "--controllers-only", "--out", tmp_path / "r.mcap")):
        result = cosim(*command)  # even equal to itself: incomplete is its first line, and exit 1
        assert result.returncode == 1, result.stderr
        assert result.stdout.startswith(f"INCOMPLETE: {tmp_path / 'fixed.mcap'}: the log ends at t = ")


def test_replay_cli_on_a_golden_log(tmp_path, fmus):
    for extra in ((), ("--controllers-only",)):
        result = cosim("replay", GOLDEN_LOG, "--out", tmp_path / "replayed.mcap", *extra)
        assert result.returncode == 0, result.stdout + result.stderr
        assert "within tolerance" in result.stdout


@pytest.mark.parametrize("options, words", [
    (["--tol", "/plant.nosuch=1"], "channel /plant has no field 'nosuch'"),
    (["--tol", "/plnt.x=1"], "no channel '/plnt'"),
    (["--tol", "/planner.mode=1"], "strings, which must be equal"),
    (["--rtol", "-1"], "rtol = -1.0: must be a finite number >= 0"),
    (["--atol", "nan"], "atol = nan: must be a finite number >= 0"),
    (["--atol", "inf"], "atol = inf: must be a finite number >= 0"),
])
def test_compare_refuses_unknown_signals_and_bad_tolerances(options, words):
    result = cosim("compare", GOLDEN_LOG, GOLDEN_LOG, *options)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.count("\n") == 1 and words in result.stderr, result.stderr


def test_replay_refuses_a_misspelt_tolerance_before_it_runs(tmp_path):
    result = cosim("replay", GOLDEN_LOG, "--controllers-only", "--tol", "/controler.u2=1e-6",
                   "--out", tmp_path / "r.mcap")
    assert result.returncode == 2 and "no channel '/controler'" in result.stderr
    assert not (tmp_path / "r.mcap").exists()


def test_assert_log_matches_refuses_a_misspelt_signal():
    from cosim.analysis.testing import assert_log_matches

    with pytest.raises(ValueError, match="no channel '/controler'"):
        assert_log_matches(GOLDEN_LOG, GOLDEN_LOG, tolerances={"/controler.u2": 1e-6})
    with pytest.raises(ValueError, match="must be a finite number >= 0"):
        assert_log_matches(GOLDEN_LOG, GOLDEN_LOG, rtol=-1.0)
    assert_log_matches(GOLDEN_LOG, GOLDEN_LOG, tolerances={"/controller.u2": 1e-6})  # a real signal is fine
