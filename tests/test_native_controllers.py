"""The C controllers (controllers/c/) against the Python blocks, back to back: fed the same
measured positions at every step of a closed loop with the plant FMU, every output equal, reals
bit for bit; and the C model's own contract (config checks, state, build, sanitizers)."""

from __future__ import annotations

import ctypes
import dataclasses
import json
import math
import random
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, SCENARIOS
from test_beyond_paper import GRAZES, grazing_scenario
from cosim.analysis import back_to_back
from cosim.campaigns import robustness
from cosim.errors import ScenarioError
from cosim.loop.blocks import ControllerChain
from cosim.loop.scenario import Avoidance, Heol, Mfpc, PurePursuit, Synchronisation, bundled_scenarios, load
from cosim.loop.scenario import Simulation as SimulationSettings
from cosim.native import binding, build, settings
from cosim.native.binding import NativeControllers

C_SOURCES = ROOT / "controllers" / "c"
DRIVERS = Path(__file__).parent / "c"
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g"]
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wconversion", "-Wsign-conversion",
          "-Wdouble-promotion", "-Wstrict-prototypes", "-Wmissing-prototypes", "-Wcast-qual", "-Wformat=2",
          "-Wundef", "-Werror"]
# back-to-back draws in the suite (bench/b2b_model.py runs 1000 per controller)
ROBUSTNESS_DRAWS = {"heol": 100, "mfpc": 80, "pure_pursuit": 40}
VARIED_DRAWS = 60


@pytest.fixture(scope="session")
def library(fmu_cache):
    return build.cached_library()


def _report(comparison: back_to_back.Comparison, label: str) -> str:
    lines = [f"{label}: {len(comparison.differences)} outputs differ"]
    for name, d in sorted(comparison.differences.items(), key=lambda item: item[1].first_k):
        lines.append(f"  {name}: {d.steps} steps from k = {d.first_k}, worst {d.worst:.3g}, first {d.example}")
    return "\n".join(lines)


# ---- back to back -------------------------------------------------------------------------

C_SCENARIOS = [name for name, path in sorted(bundled_scenarios().items()) if load(path)[0].controller.kind != "nmpc"]


@pytest.mark.parametrize("name", C_SCENARIOS)
def test_a_bundled_scenario_gives_the_same_bits_in_c(name, fmus, library):
    scenario, _ = load(SCENARIOS / f"{name}.toml")
    comparison = back_to_back.run(scenario, fmus[2], library, state_check_at=700)
    assert comparison.equal, _report(comparison, name)
    assert comparison.steps == scenario.n_steps + 1 and comparison.compared > 30 * comparison.steps
    if scenario.obstacles:
        assert comparison.modes & {"bypass_left", "bypass_right"} and comparison.max_detected == 1


def _robustness_scenario(controller: str, index: int):
    scenario, drawn = robustness.draw(robustness.base_scenario("heol" if controller == "pure_pursuit" else controller),
                                      0, index)
    if controller == "pure_pursuit":
        scenario = dataclasses.replace(scenario, controller=PurePursuit())
    return scenario, drawn


@pytest.mark.parametrize("controller", list(ROBUSTNESS_DRAWS))
def test_the_robustness_draws_give_the_same_bits_in_c(controller, fmus, library):
    """The robustness campaign's geometries (cosim/campaigns/robustness.py): circles and
    polygons near R1, starts on and off the path (in a danger zone too), sensing 1 to 5 m,
    synchronisation on and off, wind and noise."""
    total = back_to_back.Comparison()
    failed, kinds, synchronised = [], set(), 0
    for index in range(ROBUSTNESS_DRAWS[controller]):
        scenario, drawn = _robustness_scenario(controller, index)
        comparison = back_to_back.run(scenario, fmus[2], library)
        if not comparison.equal:
            failed.append(_report(comparison, f"{controller} draw {index} {drawn}"))
        total.merge(comparison)
        kinds.add(drawn["kind"])
        synchronised += drawn["sync"]
    assert not failed, "\n".join(failed[:5])
    assert total.modes == set(settings.MODES)
    assert kinds == {"circle", "polygon"} and synchronised > 0


def _beyond_paper(controller: str, obstacle: dict, start=None, sensing: float = 4.0):
    """A scenario of tests/test_beyond_paper.py: the perturbed scenario with one obstacle."""
    from cosim.campaigns import campaign
    from cosim.loop.scenario import from_dict, to_dict

    data = campaign.plain(to_dict(robustness.base_scenario(controller)))
    data["obstacles"] = [obstacle]
    if start is not None:
        data["start"] = {"x_m": start[0], "y_m": start[1]}
    data["avoidance"]["sensing_range_m"] = sensing
    data["disturbance"]["seed"], data["noise"]["seed"] = 3, 1003
    return from_dict(data)


def _circle(x, y, r):
    return {"kind": "circle", "center_m": [x, y], "radius_m": r}


BEYOND_PAPER = {
    "start beside a zone": (_circle(0.9, 0.0, 0.6), (0.0, 0.0), 4.0),
    "start below a zone": (_circle(0.0, 0.9, 0.6), (0.0, 0.0), 4.0),
    "start in a polygon's zone": ({"kind": "polygon", "vertices_m": [[0.6, -0.4], [1.4, -0.3], [1.2, 0.7],
                                                                      [0.5, 0.5]]}, (0.2, 0.2), 4.0),
    "below a steep stretch": (_circle(10.0, -1.2, 0.8), None, 4.0),
    "sensing 1 m": (_circle(13.0, -2.0, 0.8), None, 1.0),
}


@pytest.mark.parametrize("case", BEYOND_PAPER)
@pytest.mark.parametrize("controller", ["heol", "mfpc"])
def test_the_beyond_paper_geometries_give_the_same_bits_in_c(controller, case, fmus, library):
    """Starts inside a danger zone (the escape), an obstacle below R1's steepest descent (MFPC's
    heading-limited bypass at reduced margins), late sensing."""
    obstacle, start, sensing = BEYOND_PAPER[case]
    scenario = _beyond_paper(controller, obstacle, start, sensing)
    comparison = back_to_back.run(scenario, fmus[2], library)
    assert comparison.equal, _report(comparison, f"{controller}, {case}")
    assert comparison.modes & {"bypass_left", "bypass_right"}


@pytest.mark.parametrize("case", GRAZES)
def test_a_reference_that_grazes_a_zone_gives_the_same_bits_in_c(case, fmus, library):
    comparison = back_to_back.run(grazing_scenario(case), fmus[2], library)
    assert comparison.equal, _report(comparison, case)
    assert comparison.modes & {"bypass_left", "bypass_right"}


@pytest.mark.parametrize("controller", ["heol", "mfpc"])
def test_a_car_pushed_into_a_zone_gets_the_same_way_out_in_c(controller, library):
    """tests/test_beyond_paper.py's push: beside a straight reference, the measured position
    jumps deep into a danger zone at t = 4.5 s; both chains follow their own active reference."""
    from controllers.geometry import Circle
    from controllers.references import Line

    scenario, _ = load(SCENARIOS / f"{controller}_nominal.toml")
    scenario = dataclasses.replace(scenario, reference=Line(), obstacles=(Circle(center_m=(5.0, -1.2), radius_m=0.5),))
    chain, native = ControllerChain(scenario), NativeControllers(scenario, library=library)
    comparison = back_to_back.Comparison()
    x, y = 0.0, 0.0
    for k in range(800):
        if k == 450:
            x, y = 4.8, -0.52
        python = chain.step(k, k * 0.01, {"x_meas": x, "y_meas": y})
        back_to_back.compare_records(k, python, native.step(k, x, y), comparison)
        comparison.modes.add(python["planner"]["mode"])
        x, y = python["planner"]["x_ref"], python["planner"]["y_ref"]
    assert comparison.equal, _report(comparison, f"{controller}, pushed in")
    assert comparison.modes & {"bypass_left", "bypass_right"}


NEAR_ANGLES_DEG = tuple(range(0, 360, 60))
NEAR_DISTANCES_M = (0.05, 0.5)


@pytest.mark.parametrize("controller", ["heol", "mfpc"])
def test_near_starts_give_the_same_bits_in_c(controller, fmus, library):
    """A slice of bench/near_start.py's grid (robustness.near_scenario): starts 0.05 and 0.5 m
    from each of the 8 near obstacles (circles and polygons), every 60 degrees round it,
    synchronisation off and on (seeds 0 to 15). They take the planner's ways out of a zone:
    straight away from the obstacle (a polygon's nearest side, or its vertex mean from a
    measured position inside it), MFPC's forward escape straight up or down (ties, a probe
    from inside the obstacle), plans from the car and from a junction's point, envelopes from
    the car that cross the reference or meet it with no zone ahead, a bypass behind r_now."""
    base = robustness.base_scenario(controller)
    total = back_to_back.Comparison()
    failed = []
    for seed in range(16):
        for angle in NEAR_ANGLES_DEG:
            for distance in NEAR_DISTANCES_M:
                scenario, drawn = robustness.near_scenario(base, seed, angle, distance)
                comparison = back_to_back.run(scenario, fmus[2], library)
                if not comparison.equal:
                    failed.append(_report(comparison, f"{controller} near start {drawn}"))
                total.merge(comparison)
    assert not failed, "\n".join(failed[:5])
    assert total.modes == set(settings.MODES)


def test_varied_geometries_give_the_same_bits_in_c(fmus, library):
    """back_to_back.varied_scenario: several obstacles, every reference kind and tracker, zero
    margins, other steps."""
    total = back_to_back.Comparison()
    failed, kinds, steps = [], set(), set()
    for index in range(VARIED_DRAWS):
        try:
            scenario = back_to_back.varied_scenario(index)
        except ScenarioError:
            continue
        kinds.add((type(scenario.reference).__name__, scenario.controller.kind))
        steps.add(scenario.simulation.step_s)
        comparison = back_to_back.run(scenario, fmus[2], library)
        if not comparison.equal:
            failed.append(_report(comparison, f"varied draw {index}"))
        total.merge(comparison)
    assert not failed, "\n".join(failed[:5])
    assert len(kinds) >= 8 and len(steps) == 3 and total.max_detected >= 4
    assert total.modes == set(settings.MODES)


def test_a_difference_is_reported(fmus, library):
    """The comparison can fail: a C chain with another gain, and records that differ only by
    the sign of a zero or by a string."""
    scenario, _ = load(SCENARIOS / "heol_nominal.toml")
    chain = ControllerChain(scenario)
    config = binding.config_of(scenario)
    config.controller.gain_x_per_s = 2.0 + 1e-12
    native = NativeControllers(config=config, library=library)
    comparison = back_to_back.Comparison()
    x, y = scenario.start_position()
    for k in range(300):
        back_to_back.compare_records(k, chain.step(k, k * 0.01, {"x_meas": x, "y_meas": y}),
                                     native.step(k, x, y), comparison)
        x, y = x + 0.011, y + 0.009
    assert not comparison.equal and "controller.u1" in comparison.differences
    assert 0.0 < comparison.worst() < 1e-9
    zero = back_to_back.Comparison()
    back_to_back.compare_records(0, {"b": {"v": 0.0, "s": "[]"}}, {"b": {"v": -0.0, "s": "[ ]"}}, zero)
    assert set(zero.differences) == {"b.v", "b.s"}


# ---- state ----------------------------------------------------------------------------------

def _positions(n: int, seed: int = 3):
    """A path that meets heol_nominal's obstacle: x along the reference, y wandering."""
    rng = random.Random(seed)
    return [(0.01 * k * 1.02, 3.0 * math.sin(math.pi * 0.01 * k / 10.0) + rng.uniform(-0.05, 0.05)) for k in range(n)]


def _steps(native, positions, start):
    return [json.dumps(native.step(start + i, x, y)) for i, (x, y) in enumerate(positions)]


def test_a_saved_state_restores_bit_for_bit_here_and_in_another_process(tmp_path, library):
    """Run k steps, save, run on, restore, run again: the same outputs (json.dumps of floats
    is their repr: bit for bit); the state as bytes into a fresh instance in another process:
    the same again."""
    scenario, _ = load(SCENARIOS / "heol_nominal.toml")
    positions = _positions(1400)
    native = NativeControllers(scenario, library=library)
    _steps(native, positions[:900], 0)
    state = native.save()
    assert isinstance(state, bytes) and len(state) < native.memory_size
    after = _steps(native, positions[900:], 900)
    assert any('"bypass_left"' in record or '"rejoin"' in record for record in after)
    native.restore(state)
    assert _steps(native, positions[900:], 900) == after
    assert NativeControllers.from_state(state, library=library).save() == state
    (tmp_path / "state.bin").write_bytes(state)
    (tmp_path / "positions.json").write_text(json.dumps(positions[900:]))
    child = ("import json, sys; from cosim.native.binding import NativeControllers\n"
             "native = NativeControllers.from_state(open(sys.argv[1], 'rb').read(), library=sys.argv[3])\n"
             "positions = json.load(open(sys.argv[2]))\n"
             "print(json.dumps([json.dumps(native.step(900 + i, x, y)) for i, (x, y) in enumerate(positions)]))\n")
    result = subprocess.run([sys.executable, "-c", child, str(tmp_path / "state.bin"), str(tmp_path / "positions.json"),
                             str(library)], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == after


def test_a_damaged_or_foreign_state_is_refused_with_a_message(library):
    scenario, _ = load(SCENARIOS / "mfpc_nominal.toml")
    native = NativeControllers(scenario, library=library)
    for k, (x, y) in enumerate(_positions(50)):
        native.step(k, x, y)
    state = native.save()
    with pytest.raises(ValueError, match="bad magic"):
        native.restore(b"XXXX" + state[4:])
    with pytest.raises(ValueError, match="state: "):
        native.restore(state[:-8])
    other = NativeControllers(load(SCENARIOS / "heol_track.toml")[0], library=library)
    other_state = other.save()
    bigger = dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, window_s=3.0))
    with pytest.raises(ValueError, match="needs .* bytes of instance memory"):
        native.restore(NativeControllers(bigger, library=library).save())
    native.restore(other_state)  # a state carries its config: this instance is now heol_track's
    assert native.save() == other_state


# ---- the config -------------------------------------------------------------------------------

def _refused(scenario_or_config, pattern: str, library) -> None:
    with pytest.raises(ScenarioError, match=pattern):
        if isinstance(scenario_or_config, binding.Config):
            NativeControllers(config=scenario_or_config, library=library)
        else:
            NativeControllers(scenario_or_config, library=library)


def test_a_config_beyond_the_maxima_or_with_a_bad_value_is_refused_naming_it(library):
    scenario, _ = load(SCENARIOS / "heol_nominal.toml")
    circle = scenario.obstacles[0]
    many = dataclasses.replace(scenario, obstacles=tuple(dataclasses.replace(circle, center_m=(10.0 + i, 30.0))
                                                         for i in range(settings.MAX_OBSTACLES + 1)))
    _refused(many, r"^obstacle_count = 17: must be 0 to 16", library)
    assert NativeControllers(dataclasses.replace(many, obstacles=many.obstacles[:16]), library=library)
    polygon = load(SCENARIOS / "heol_nominal.toml")[0].obstacles[0]
    from controllers.geometry import Polygon
    round_one = Polygon(vertices_m=tuple((30.0 + math.cos(2 * math.pi * j / 33), math.sin(2 * math.pi * j / 33))
                                         for j in range(33)))
    _refused(dataclasses.replace(scenario, obstacles=(polygon, round_one)),
             r"^obstacle\[1\]\.vertex_count = 33: more than the 32 vertices allowed", library)
    from cosim.loop.scenario import Nmpc
    _refused(dataclasses.replace(scenario, controller=Nmpc()), r"controller.kind = 'nmpc'", library)
    cases = [("controller.window_s", -1.0, r"^controller\.window_s = -1\.0: must be > 0$"),
             ("controller.window_s", 0.01, r"^controller\.window_s = 0\.01: must span at least 2 steps of 0\.01 s$"),
             ("controller.window_s", 200.0, r"^controller\.window_s = 200\.0: more than 10000 steps of 0\.01 s$"),
             ("controller.gain_y_per_s", math.nan, r"^controller\.gain_y_per_s: expected a finite number, got nan$"),
             ("avoidance.margin_m", -0.1, r"^avoidance\.margin_m = -0\.1: must be >= 0$"),
             ("synchronisation.enabled", 2, r"^synchronisation\.enabled = 2: must be one of 0, 1$"),
             ("simulation.step_s", 1e-5, r"^simulation\.step_s = 1e-05: the planner's 20 s horizon"),
             ("obstacle[0].radius", 0.0, r"^obstacle\[0\]\.radius = 0\.0: must be > 0$"),
             ("obstacle[0].kind", 5, r"^obstacle\[0\]\.kind = 5: must be one of"),
             ("reference.kind", -1, r"^reference\.kind = -1: must be one of")]
    for field, value, pattern in cases:
        config = binding.config_of(scenario)
        binding.assign(config, field, value)
        _refused(config, pattern, library)
    config = binding.config_of(dataclasses.replace(scenario, controller=Mfpc()))
    config.controller.u2_limit_rad = 1.6
    _refused(config, r"^controller\.u2_limit_rad = 1\.6: must be < 1\.5708$", library)
    config = binding.config_of(dataclasses.replace(scenario, obstacles=(round_one,)))
    config.obstacle[0].vertex_count = 5
    config.obstacle[0].vertex[2].x, config.obstacle[0].vertex[2].y = 30.0, 0.0  # a dent
    _refused(config, r"^obstacle\[0\]: the polygon is not strictly convex", library)


def test_the_settings_table_covers_the_config_and_the_scenario(library):
    """Every setting names a field of ControllersConfig; every number and switch of the
    scenario tables the C model takes has its setting; the C defaults are the scenario's."""
    config = binding.Config()
    names = [s.name for s in settings.SETTINGS]
    assert len(names) == len(set(names))
    for setting in settings.SETTINGS:
        binding.assign(config, setting.field, 1)  # raises for a field that does not exist
        assert setting.type in ("Real", "Integer", "Boolean")
    for table, part in (("controller", Heol()), ("controller", Mfpc()), ("controller", PurePursuit()),
                        ("avoidance", Avoidance()), ("synchronisation", Synchronisation())):
        for f in dataclasses.fields(part):
            if f.name != "kind":
                assert f"{table}.{f.name}" in settings.BY_NAME, f"{table}.{f.name}"
    lib = binding.load(str(library))
    defaults = binding.Config()
    lib.controllers_config_defaults(ctypes.byref(defaults))
    assert defaults.simulation.step_s == SimulationSettings().step_s
    for part in (Heol(), Avoidance(), Synchronisation(), PurePursuit()):
        table = "controller" if hasattr(part, "kind") else type(part).__name__.lower()
        for f in dataclasses.fields(part):
            if f.name != "kind":
                assert getattr(getattr(defaults, table), f.name) == getattr(part, f.name), f"{table}.{f.name}"
    for f in dataclasses.fields(Mfpc()):
        if f.name not in ("kind", "window_s"):  # window_s: one field, HEOL's default
            assert getattr(defaults.controller, f.name) == getattr(Mfpc(), f.name), f.name
    from cosim.export.interface import MODES
    assert settings.MODES == MODES


def test_the_memory_is_sized_from_the_config(library):
    scenario, _ = load(SCENARIOS / "heol_nominal.toml")
    sizes = {}
    for window in (0.5, 5.0):
        for step in (0.01, 0.02):
            changed = dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, window_s=window),
                                          simulation=dataclasses.replace(scenario.simulation, step_s=step))
            sizes[window, step] = NativeControllers(changed, library=library).memory_size
    assert sizes[5.0, 0.01] > sizes[0.5, 0.01] > sizes[0.5, 0.02]
    assert sizes[5.0, 0.01] - sizes[0.5, 0.01] == pytest.approx(450 * 8 * 8, abs=64)  # 8 doubles per sample


# ---- the C itself ---------------------------------------------------------------------------

def _compiler() -> str:
    return shutil.which("gcc") or shutil.which("cc")


def test_the_c_compiles_without_a_warning(tmp_path):
    result = subprocess.run([_compiler(), *STRICT, "-O2", "-fPIC", "-shared", *(f"-I{folder}" for folder in build.FOLDERS),
                             "-o", str(tmp_path / "lib.so"), *map(str, build.sources()), "-lm"], capture_output=True,
                            text=True)
    assert result.returncode == 0 and result.stderr == "", result.stderr


def test_the_c_is_clean_under_sanitizers(tmp_path):
    """tests/c/drive_controllers.c: closed loops for the three trackers (a circle and a polygon,
    starts in a danger zone), save/restore in the instance and in a fresh one, 300 damaged
    states, refused configs and calls, the instance memory malloc'ed to the exact size."""
    program = tmp_path / "drive_controllers"
    result = subprocess.run([_compiler(), "-std=c99", "-ffp-contract=off", *SANITIZE, *(f"-I{folder}" for folder in build.FOLDERS),
                             "-o", str(program), str(DRIVERS / "drive_controllers.c"), *map(str, build.sources()), "-lm"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    result = subprocess.run([str(program)], capture_output=True, text=True,
                            env={"ASAN_OPTIONS": "detect_leaks=1", "UBSAN_OPTIONS": "print_stacktrace=1"})
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.rstrip().endswith("ok")
    assert "Sanitizer" not in result.stderr and "runtime error" not in result.stderr, result.stderr


def test_python_float_semantics_in_c(tmp_path):
    """repr(x) (shortest round-trip digits, Python's layout) and round(x, 3) as the C writes
    them, against Python's, on random bit patterns, magnitudes, integers, and every power of
    two and of ten."""
    probe = tmp_path / "probe.so"
    result = subprocess.run([_compiler(), *build.FLAGS, *(f"-I{folder}" for folder in build.FOLDERS), "-o", str(probe),
                             str(DRIVERS / "pyfloat_probe.c"), str(C_SOURCES / "pyfloat.c"), "-lm"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    lib = ctypes.CDLL(str(probe))
    lib.probe_repr.argtypes, lib.probe_repr.restype = [ctypes.c_double, ctypes.c_char_p], ctypes.c_int
    lib.probe_round3.argtypes, lib.probe_round3.restype = [ctypes.c_double], ctypes.c_double
    lib.probe_round.argtypes, lib.probe_round.restype = [ctypes.c_double], ctypes.c_double
    rng = random.Random(5)
    values = [struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0] for _ in range(40000)]
    values += [rng.uniform(-1e6, 1e6) for _ in range(20000)] + [round(rng.uniform(-1e4, 1e4), 3) for _ in range(20000)]
    values += [float(rng.getrandbits(rng.randint(1, 64))) for _ in range(10000)]
    values += [float(f"1e{e}") for e in range(-323, 309)] + [math.ldexp(1.0, e) for e in range(-1074, 1024)]
    values += [0.0, -0.0, 0.5, 2.5, -2.5, 1e16, 9999999999999998.0, 0.0001, 0.00001, 0.1, 2 / 3]
    text = ctypes.create_string_buffer(32)
    wrong = []
    for x in filter(math.isfinite, values):
        lib.probe_repr(x, text)
        if text.value.decode() != repr(x):
            wrong.append(("repr", repr(x), text.value))
        if abs(x) < 1e300 and struct.pack("<d", lib.probe_round3(x)) != struct.pack("<d", round(x, 3)):
            wrong.append(("round3", repr(x), lib.probe_round3(x)))
        if abs(x) < 2**62 and lib.probe_round(x) != round(x):
            wrong.append(("round", repr(x), lib.probe_round(x)))
    assert wrong == []


def test_the_library_is_cached_and_a_missing_compiler_is_one_line(tmp_path, library, monkeypatch):
    assert build.cached_library() == library
    assert library.parent.parent == Path(build.cache_root()) and library.name == build.LIBRARY_NAME
    before = library.stat().st_mtime_ns
    assert build.cached_library() == library and library.stat().st_mtime_ns == before
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(build.NativeBuildError, match=r"^no C compiler found for the C controllers: looked for \$CC, cc "
                                                     r"and gcc \(install one"):
        build.compiler()
    result = subprocess.run([sys.executable, "-m", "cosim.native.build"], capture_output=True, text=True,
                            env={"PATH": str(tmp_path), "DUBINS_COSIM_CACHE": str(tmp_path)}, cwd=ROOT)
    assert result.returncode == 1 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert result.stderr.startswith("error: no C compiler found")
