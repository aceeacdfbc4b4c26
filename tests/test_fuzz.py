"""Deterministic fuzzing of the command line: mutated scenarios and damaged logs, generated here
from the bundled scenarios and a golden log. Every command must end with its documented exit
code (0 done, 1 a run failed, 2 bad input) and one line on stderr: never a traceback, never a
hang, never an output file at a path that is one of its inputs.

The commands run in this process (cosim.cli.main), each under a timer, so that the 500+150
cases fit in well under a minute.
"""

from __future__ import annotations

import contextlib
import io
import math
import random
import signal
import tomllib

import pytest

from conftest import GOLDEN, SCENARIOS
from cosim.cli import main

N_SCENARIOS = 520
N_LOGS = 160
TIMEOUT_S = 20


class Hang(Exception):
    pass


def _command(*argv) -> tuple[int, str]:
    """(exit code, stderr) of `cosim ARGV` in this process, under a timer."""
    def alarm(signum, frame):
        raise Hang(f"cosim {' '.join(map(str, argv))} ran for more than {TIMEOUT_S} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(TIMEOUT_S)
    err = io.StringIO()
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            code = main([str(a) for a in argv])
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    return code, err.getvalue()


def _toml(value) -> str:
    """A TOML value (the mutations need ints of any size, nan and inf, which json cannot say)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def _document(data: dict) -> str:
    lines = [f"{k} = {_toml(v)}" for k, v in data.items() if not isinstance(v, (dict, list)) or
             (isinstance(v, list) and not all(isinstance(i, dict) for i in v)) or (isinstance(v, list) and not v)]
    for key, value in data.items():
        if isinstance(value, dict):
            lines.append(f"[{key}]")
            lines += [f"{k} = {_toml(v)}" for k, v in value.items()]
        elif isinstance(value, list) and value and all(isinstance(i, dict) for i in value):
            for item in value:
                lines.append(f"[[{key}]]")
                lines += [f"{k} = {_toml(v)}" for k, v in item.items()]
    return "\n".join(lines) + "\n"


ODD_VALUES = [0, -1, 1e308, -1e308, float("nan"), float("inf"), -float("inf"), 10**400, 2**31, -2**63, True, "two",
              [], [1.0], {}, {"kind": "circle"}, 1e-300, 2.0, 3, 0.5, 1e9, "", "../../x"]


def _mutate(data: dict, rng: random.Random) -> dict:
    """One to three changes: a value replaced by an odd one, a key deleted, a table replaced."""
    data = tomllib.loads(_document(data))  # a deep copy
    for _ in range(rng.randint(1, 3)):
        table = rng.choice(list(data))
        node = data[table]
        if isinstance(node, list) and node and isinstance(node[0], dict):
            node = rng.choice(node)
        if isinstance(node, dict) and node and rng.random() < 0.85:
            key = rng.choice(list(node))
            if rng.random() < 0.15:
                del node[key]
            else:
                node[key] = rng.choice(ODD_VALUES)
        else:
            data[table] = rng.choice(ODD_VALUES)
    return data


def _scenarios():
    rng = random.Random(20261214)
    bases = [tomllib.loads(p.read_text()) for p in sorted(SCENARIOS.glob("*.toml"))]
    texts = []
    for i in range(N_SCENARIOS):
        if i % 10 == 9:  # raw text damage: a line dropped, a cut, deep nesting
            text = _document(rng.choice(bases))
            lines = text.splitlines()
            choice = i % 3
            if choice == 0:
                del lines[rng.randrange(len(lines))]
                texts.append("\n".join(lines))
            elif choice == 1:
                texts.append(text[: rng.randrange(len(text))])
            else:
                texts.append("deep = " + "[" * 3000 + "]" * 3000 + "\n")
        else:
            texts.append(_document(_mutate(rng.choice(bases), rng)))
    return texts


def test_no_mutated_scenario_ends_in_a_traceback(tmp_path, fmus):
    codes = {0: 0, 1: 0, 2: 0}
    scenario, out = tmp_path / "s.toml", tmp_path / "out.mcap"
    for i, text in enumerate(_scenarios()):
        # short runs: the cases are about input, not about 20 s of simulation
        scenario.write_text(text.replace("stop_time_s = 20.0", "stop_time_s = 2.0"))
        code, err = _command("run", scenario, "--out", out, "--fmu", fmus[2])
        assert code in (0, 1, 2), (i, text, err)
        assert "Traceback" not in err, (i, text, err)
        if code:
            assert err.count("\n") == 1 and err.startswith("cosim: "), (i, text, err)
        codes[code] += 1
    assert codes[2] > 150 and codes[0] > 50  # the mutations found both kinds
    assert scenario.read_text()  # the input was never overwritten


def _damaged_logs(golden: bytes):
    rng = random.Random(7)
    n = len(golden)
    for i in range(N_LOGS):
        data = bytearray(golden)
        kind = i % 6
        if kind == 0:  # a byte flipped in the header
            data[rng.randrange(8, 200)] ^= 1 << rng.randrange(8)
        elif kind == 1:  # a byte flipped in the data section (chunks)
            data[rng.randrange(200, n - 1500)] ^= 1 << rng.randrange(8)
        elif kind == 2:  # a byte flipped in the summary
            data[rng.randrange(n - 1000, n - 8)] ^= 1 << rng.randrange(8)
        elif kind == 3:  # a cut
            data = data[: rng.randrange(0, n)]
        elif kind == 4:  # a huge length field at the start of some record
            at = rng.randrange(8, n - 16)
            data[at + 1:at + 9] = (2**62 + rng.randrange(2**20)).to_bytes(8, "little")
        else:  # a run of garbage
            at = rng.randrange(8, n - 200)
            data[at:at + 100] = bytes(rng.randrange(256) for _ in range(100))
        yield i, bytes(data)


@pytest.fixture(scope="module")
def short_log(tmp_path_factory, fmus):
    """heol_nominal cut to 3 s (the obstacle seen, the bypass begun): a log small enough to
    damage 160 times over in seconds."""
    folder = tmp_path_factory.mktemp("short")
    scenario = folder / "heol_nominal.toml"
    scenario.write_text((SCENARIOS / "heol_nominal.toml").read_text().replace("stop_time_s = 20.0", "stop_time_s = 3.0"))
    code, err = _command("run", scenario, "--out", folder / "short.mcap", "--fmu", fmus[2])
    assert code == 0, err
    return folder / "short.mcap"


def test_no_damaged_log_ends_in_a_traceback_or_is_read_as_intact(tmp_path, short_log):
    golden_path = short_log
    golden = golden_path.read_bytes()
    damaged, recovered = tmp_path / "damaged.mcap", tmp_path / "recovered.mcap"
    read_ok = 0
    for i, data in _damaged_logs(golden):
        damaged.write_bytes(data)
        commands = [["metrics", damaged], ["compare", damaged, golden_path], ["recover", damaged, recovered],
                    ["metrics", recovered]]
        if i % 8 == 0:  # the slower readers, on a share of the logs
            commands += [["plot", damaged, "-o", tmp_path / "f"],
                         ["replay", damaged, "--controllers-only", "--out", tmp_path / "r.mcap"]]
        for argv in commands:
            if argv[0] == "metrics" and argv[1] == recovered and not recovered.exists():
                continue
            code, err = _command(*argv)
            assert code in (0, 1, 2), (i, argv, err)
            assert "Traceback" not in err, (i, argv, err)
            if code:
                assert err.strip().count("\n") == 0 and err.startswith("cosim: "), (i, argv, err)
            if argv[0] == "metrics" and argv[1] == damaged and code == 0:
                read_ok += 1
        recovered.unlink(missing_ok=True)
        assert damaged.read_bytes() == data  # no command wrote over its input
    # only flips that fall in bytes no check covers (a chunk's padding, say) may read as intact
    assert read_ok <= N_LOGS // 20, read_ok


@pytest.mark.parametrize("argv, words", [
    (["run", "heol_track", "--live", "--live-port", "70000"], "--live-port 70000"),
    (["run", "heol_track", "--fmu", "{not_fmu}"], "is not an FMU"),
    (["replay", "{golden}", "--out", "{golden}"], "is an input of the command"),
    (["run", "{scenario}", "--out", "{scenario}"], "is an input of the command"),
    (["recover", "{golden}", "{golden}"], "is an input of the command"),
])
def test_more_bad_input_is_one_line(tmp_path, fmus, argv, words):
    not_fmu = tmp_path / "plant.fmu"
    not_fmu.write_text("not a zip")
    scenario = tmp_path / "s.toml"
    scenario.write_text((SCENARIOS / "heol_track.toml").read_text())
    golden = tmp_path / "golden.mcap"
    golden.write_bytes((GOLDEN / "heol_nominal.mcap").read_bytes())
    before = {p: p.read_bytes() for p in (not_fmu, scenario, golden)}
    values = {"not_fmu": not_fmu, "golden": golden, "scenario": scenario}
    code, err = _command(*[a.format(**values) for a in argv])
    assert code == 2 and words in err and err.count("\n") == 1, err
    assert {p: p.read_bytes() for p in before} == before
