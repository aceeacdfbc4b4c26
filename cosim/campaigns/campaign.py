"""Monte Carlo campaigns: many runs of one scenario over disturbance and noise seeds and, on
request, ranges of scenario values; on local worker processes or on a Dask cluster.

Run i draws its seeds and varied values from numpy's generator seeded with
(campaign seed, i) alone, so the table is the same with 1 or K workers, locally or on Dask.
Runs keep no log: their metrics come from the signals held in memory. The failed runs and the
worst ones are run again afterwards, deterministically, with full MCAP logging.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np

from cosim.errors import require
from cosim.fmi.fmu import Fmu
from cosim.analysis.metrics import Metrics, compute
from cosim.log.recorder import Log, SignalRecorder
from cosim.loop.scenario import Scenario, ScenarioError, from_dict, to_dict, to_record
from cosim.loop import native
from cosim.loop.blocks import plant_parameters, system
from cosim.loop.run import controller_ns, plant_block

SEED_LIMIT = 2**31 - 1


@dataclasses.dataclass(frozen=True)
class Vary:
    """A scenario value drawn uniformly in [low, high], named by its path: avoidance.margin_m,
    obstacles.0.radius_m, obstacles.0.center_m.1, start.x_m ..."""

    key: str
    low: float
    high: float

    @classmethod
    def parse(cls, text: str) -> Vary:
        key, sep, bounds = text.partition("=")
        low, colon, high = bounds.partition(":")
        try:
            low_value, high_value = float(low), float(high)
        except ValueError:
            low_value = high_value = math.nan
        if not sep or not colon or not key or not (low_value <= high_value) or not math.isfinite(high_value - low_value):
            raise ValueError(f"--vary {text!r}: expected KEY=LOW:HIGH, finite numbers with LOW <= HIGH")
        return cls(key, low_value, high_value)


def _set(data, path: list[str], value: float, key: str) -> None:
    """Set data[path] = value in the plain-data scenario, or say which part does not exist."""
    node = data
    for i, part in enumerate(path):
        last = i == len(path) - 1
        if isinstance(node, (list, tuple)):
            if not part.isdigit() or int(part) >= len(node):
                raise ScenarioError(f"--vary {key}: {'.'.join(path[:i + 1])} does not exist")
            if last:
                node[int(part)] = value
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            if last:
                node[part] = value
            node = node[part]
        else:
            raise ScenarioError(f"--vary {key}: {'.'.join(path[:i + 1])} does not exist")


def vary_keys() -> list[str]:
    """The scenario values --vary can draw, as paths: every number of every table (for the
    controller and the reference, by kind), and an obstacle's (I: its index)."""
    import typing

    from cosim.loop.scenario import KINDS, Scenario as Whole

    def numbers(cls, prefix: str) -> list[str]:
        hints = typing.get_type_hints(cls)
        return [f"{prefix}.{f.name}" for f in dataclasses.fields(cls) if hints[f.name] is float]

    keys = []
    for f in dataclasses.fields(Whole):
        if f.name in ("reference", "controller"):
            for kind, cls in KINDS[f.name].items():
                keys += [f"{key} ({kind})" for key in numbers(cls, f.name)]
        elif f.name == "obstacles":
            keys += ["obstacles.I.center_m.0", "obstacles.I.center_m.1", "obstacles.I.radius_m",
                     "obstacles.I.vertices_m.V.0", "obstacles.I.vertices_m.V.1"]
        elif f.name == "start":
            keys += ["start.x_m", "start.y_m"]
        elif dataclasses.is_dataclass(f.default):
            keys += numbers(type(f.default), f.name)
    return keys


def check_varies(base: Scenario, varies: list[Vary]) -> None:
    """Every --vary key names a value of the scenario, and its range holds a valid value at one
    end at least (ScenarioError otherwise). A range that is valid in part is the runs' business:
    a run that draws an invalid value fails alone, as a row of the table."""
    for vary in varies:
        problems = []
        for end in (vary.low, vary.high):
            data = plain(to_dict(base))
            _set(data, vary.key.split("."), end, vary.key)
            try:
                from_dict(data, f"--vary {vary.key}")
            except ScenarioError as error:
                problems.append(error)
        if len(problems) == 2:
            raise problems[0]


def plain(value):
    """to_dict's tuples as lists, so that nested values can be set."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def drawn_values(campaign_seed: int, index: int, varies: list[Vary]) -> dict:
    """The values drawn for run `index`: from (campaign seed, index) alone."""
    rng = np.random.default_rng([campaign_seed, index])
    drawn = {"disturbance.seed": int(rng.integers(0, SEED_LIMIT)), "noise.seed": int(rng.integers(0, SEED_LIMIT))}
    for vary in varies:
        drawn[vary.key] = float(rng.uniform(vary.low, vary.high))
    return drawn


def run_scenario(base: Scenario, campaign_seed: int, index: int, varies: list[Vary]) -> tuple[Scenario, dict]:
    """The scenario of run `index` and the values drawn for it (ScenarioError if they are invalid)."""
    drawn = drawn_values(campaign_seed, index, varies)
    data = plain(to_dict(base))
    if "start" not in data and "start." in " ".join(drawn):
        x, y = base.start_position()
        data["start"] = {"x_m": x, "y_m": y}
    for key, value in drawn.items():
        _set(data, key.split("."), value, key)
    return from_dict(data, f"run {index}"), drawn


# -- one run, in whichever process ---------------------------------------------------------

_instances: dict[tuple[str, str], Fmu] = {}  # one FMU instance per process, FMU file and name, reused run after run
_files: dict[str, Path] = {}  # FMUs received as bytes, written once per process
_folder: list[tuple[int, Path]] = []  # (process id, its private temporary folder), made on first use


def _private_folder() -> Path:
    """A folder only this user can read (mkdtemp), removed when the process ends: the FMUs
    received as bytes and the instances' extracted FMUs live in it."""
    if not _folder or _folder[0][0] != os.getpid():  # a forked worker makes its own
        from multiprocessing import util

        _folder[:] = [(os.getpid(), Path(tempfile.mkdtemp(prefix="dubins-campaign-")))]
        _instances.clear()
        _files.clear()
        # multiprocessing runs its finalizers when a worker process ends (atexit does not run there)
        util.Finalize(None, release, exitpriority=0)
    return _folder[0][1]


def release() -> None:
    """Free this process's FMU instances and remove its private folder: what a process that
    ran campaign runs leaves behind (the campaign's own process calls it at the end, worker
    processes when they end)."""
    for instance in _instances.values():
        instance.free()
    _instances.clear()
    _files.clear()
    if _folder and _folder[0][0] == os.getpid():
        shutil.rmtree(_folder.pop()[1], ignore_errors=True)


def _fmu_file(fmu) -> Path:
    """A path to the FMU: as given, or the bytes written to this process's private folder."""
    if not isinstance(fmu, (bytes, bytearray)):
        return Path(fmu)
    digest = hashlib.sha256(fmu).hexdigest()[:16]
    if digest not in _files:
        path = _private_folder() / f"{digest}.fmu"
        path.write_bytes(fmu)
        _files[digest] = path
    return _files[digest]


def _instance(fmu, name: str) -> Fmu:
    """This process's instance of an FMU (a path or its bytes), made on first use."""
    folder = _private_folder()  # first: a forked worker starts afresh there
    path = str(_fmu_file(fmu))
    if (path, name) not in _instances:
        _instances[(path, name)] = Fmu(path, instance_name=name, unzip_parent=folder)
    return _instances[(path, name)]


def record(scenario: Scenario, fmu, controller_fmu=None) -> tuple[Log, dict]:
    """Run a scenario with no log file: its signals in memory, and its wall times (kept out of
    the deterministic results): the controllers' median and mean us per step, the loop's seconds.
    controller_fmu: a native controller FMU (a path or its bytes) that runs the controllers,
    set to the scenario's settings (cosim.loop.native), instead of the Python blocks."""
    recorder = SignalRecorder({"scenario": to_record(scenario)})
    plant = plant_block(_instance(fmu, "plant"), plant_parameters(scenario))
    if controller_fmu is None:
        execution = system(scenario, plant, [recorder])
    else:
        controllers = native.controllers_block(_instance(controller_fmu, native.NAME), scenario)
        execution = native.system(scenario, plant, controllers, [recorder])
    started = time.perf_counter()
    execution.run()
    loop_s = time.perf_counter() - started
    micros = controller_ns(execution) / 1000.0
    return recorder.log, {"median": float(np.median(micros)), "mean": float(np.mean(micros)), "loop_s": loop_s}


def simulate(scenario: Scenario, fmu) -> tuple[dict, dict]:
    """Run a scenario with no log file: its metrics, and its wall times (see record)."""
    log, timing = record(scenario, fmu)
    return compute(log).as_dict(), timing


FAILED_TIMING = {"median": float("nan"), "mean": float("nan"), "loop_s": 0.0}


def run_task(task) -> tuple[dict, dict]:
    """One campaign run: (plain-data base scenario, campaign seed, index, varies, FMU path or
    bytes) -> (its row of the table, the controllers' median and mean us per step). A run that
    fails (a drawn value the scenario refuses, a block or the FMU failing, a diverging loop)
    is a row too, with its `error`; its metrics are NaN."""
    base, campaign_seed, index, varies, fmu = task
    drawn = drawn_values(campaign_seed, index, varies)
    try:
        scenario, drawn = run_scenario(from_dict(base), campaign_seed, index, varies)
        metrics, micros = simulate(scenario, fmu)
    except Exception as error:  # every failure of one run becomes its row: the campaign goes on
        return failed_row(index, drawn, f"{type(error).__name__}: {error}"), dict(FAILED_TIMING)
    return {"run": index, **drawn, "error": "", **metrics}, micros


def failed_row(index: int, drawn: dict, error: str) -> dict:
    nan = float("nan")
    metrics = {name: (False if name == "collision" else nan) for name in METRIC_NAMES}
    return {"run": index, **drawn, "error": error.replace("\n", " "), **metrics}


METRIC_NAMES = [f.name for f in dataclasses.fields(Metrics)]


# -- the campaign --------------------------------------------------------------------------


def tasks(base: Scenario, runs: int, campaign_seed: int, varies: list[Vary], fmu) -> list:
    data = plain(to_dict(base))
    return [(data, campaign_seed, i, list(varies), fmu) for i in range(runs)]


def run_local(task_list: list, workers: int, progress=None) -> list[tuple[dict, dict]]:
    """The runs on `workers` local processes (1: in this process), in run order. A worker
    process that dies takes no other run with it: the pool is started again, and the run that
    was going when it died is tried alone; if it kills its worker again, it is a failed row."""
    if workers <= 1:
        results = []
        for task in task_list:
            results.append(run_task(task))
            if progress:
                progress(1)
        return results
    results: dict[int, tuple[dict, dict]] = {}
    remaining = list(task_list)
    while remaining:
        try:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                chunk = max(1, len(remaining) // (20 * workers))
                for task, result in zip(remaining, pool.map(run_task, remaining, chunksize=chunk)):
                    results[task[2]] = result
                    if progress:
                        progress(1)
            remaining = []
        except BrokenProcessPool:
            remaining = [task for task in remaining if task[2] not in results]
            suspect, remaining = remaining[0], remaining[1:]
            results[suspect[2]] = _alone(suspect)
            if progress:
                progress(1)
    return [results[task[2]] for task in task_list]


def _alone(task) -> tuple[dict, dict]:
    """A run in a process of its own: its row, or a failed row if that process dies."""
    try:
        with ProcessPoolExecutor(max_workers=1) as pool:
            return pool.submit(run_task, task).result()
    except BrokenProcessPool:
        return failed_row(task[2], {}, "the worker process died during this run"), dict(FAILED_TIMING)


def _run_chunk(chunk: list, fmu) -> list[tuple[dict, dict]]:
    """Several runs in one Dask task (the FMU as bytes, scattered once to every worker)."""
    return [run_task((*task[:4], fmu)) for task in chunk]


def run_dask(task_list: list, address: str, workers: int, progress=None) -> tuple[list[tuple[dict, dict]], int]:
    """The runs on a dask.distributed cluster (`local`: a LocalCluster of `workers` processes),
    in run order, and the number of workers the cluster has. The runs go in chunks of about
    1/20 of a worker's share, so that the scheduler's cost per task does not count per run."""
    distributed = require("dask.distributed", "dask", "--dask")
    Client, LocalCluster, as_completed = distributed.Client, distributed.LocalCluster, distributed.as_completed

    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None) if address == "local" else None
    client = Client(cluster if cluster is not None else address)
    try:
        n_workers = len(client.scheduler_info()["workers"]) or workers
        size = max(1, len(task_list) // (20 * n_workers))
        chunks = [task_list[i:i + size] for i in range(0, len(task_list), size)]
        shared = client.scatter(Path(task_list[0][4]).read_bytes(), broadcast=True)
        futures = client.map(_run_chunk, chunks, fmu=shared, pure=False)
        of_chunk = {future.key: chunk for future, chunk in zip(futures, chunks)}
        results = {}
        for future in as_completed(futures):
            try:
                done = future.result()
            except Exception as error:  # the worker died (KilledWorker...): one failed row per run of the chunk
                done = [(failed_row(task[2], {}, f"the Dask worker failed: {type(error).__name__}: {error}"),
                         dict(FAILED_TIMING)) for task in of_chunk[future.key]]
            for row, micros in done:
                results[row["run"]] = (row, micros)
            if progress:
                progress(len(done))
        return [results[task[2]] for task in task_list], n_workers
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def worst_runs(results: list[dict], count: int) -> list[int]:
    """The failed runs, the runs that collided, and the `count` worst by clearance (by max
    tracking error without obstacles)."""
    failed = [r["run"] for r in results if r["collision"] or r["error"]]
    finite = [r for r in results if math.isfinite(r["min_clearance_m"])]
    if finite:
        ranked = sorted(finite, key=lambda r: (r["min_clearance_m"], r["run"]))
    else:
        ranked = sorted(results, key=lambda r: (-r["max_error_m"], r["run"]))
    worst = [r["run"] for r in ranked[:count]]
    return sorted(set(failed) | set(worst))


def summary(results: list[dict], micros: list[dict]) -> dict:
    """Counts and figures of a campaign; a failed run is no success, and its NaN metrics are
    left out of the figures."""
    clearance = np.array([r["min_clearance_m"] for r in results])
    rms = np.array([r["rms_error_m"] for r in results])
    finite = clearance[np.isfinite(clearance)]
    rms = rms[np.isfinite(rms)]
    ran = [m for m in micros if math.isfinite(m["median"])]
    return {
        "runs": len(results),
        "success_rate": float(np.mean([not (r["collision"] or r["error"]) for r in results])),
        "collisions": int(sum(r["collision"] for r in results)),
        "failed": int(sum(bool(r["error"]) for r in results)),
        "worst_clearance_m": float(finite.min()) if finite.size else None,
        "p5_clearance_m": float(np.percentile(finite, 5)) if finite.size else None,
        "median_clearance_m": float(np.median(finite)) if finite.size else None,
        "median_rms_error_m": float(np.median(rms)) if rms.size else None,
        "p95_rms_error_m": float(np.percentile(rms, 95)) if rms.size else None,
        "worst_max_error_m": float(np.nanmax([r["max_error_m"] for r in results])) if rms.size else None,
        "ctrl_median_us": float(np.median([m["median"] for m in ran])) if ran else None,
        "ctrl_mean_us": float(np.mean([m["mean"] for m in ran])) if ran else None,
    }


def write_table(results: list[dict], path: Path) -> None:
    """The table, one row per run; the columns of every row (a run that failed before its values
    were drawn lacks them: empty cells)."""
    fields = list(dict.fromkeys(name for row in results for name in row))
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=fields, restval="")
        writer.writeheader()
        for row in results:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def read_table(path: Path) -> list[dict]:
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


def write_summary(data: dict, path: Path) -> None:
    path.write_text(json.dumps(data, indent=2) + "\n")
