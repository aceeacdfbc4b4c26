"""The `cosim` command.

Exit codes: 0 success, 1 a run or build failed, 2 bad input (scenario, arguments, files).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.resources
import json
import math
import sys
import time
from pathlib import Path

# Only what every command needs is imported here; each command imports its own modules, so
# that `cosim --help` and a single run start quickly (matplotlib, for one, only for figures).
from cosim.errors import (
    FmuError,
    LogError,
    LogWriteError,
    MissingExtra,
    ScenarioError,
    SspError,
    UsageError,
)
from cosim.master.execution import ExecutionError
from fmu_plant.build import DEFAULT_OUT, BuildError, project_version

DEFAULT_SCENARIO = "heol_track"
RUNS = Path("runs")
FMU_HELP = "use this plant FMU instead of the one built from the sources"


def resolve_scenario(argument: str) -> Path:
    """A scenario file: the path as given, else the bundled scenario of that name."""
    from cosim.loop.scenario import bundled_scenarios

    path = Path(argument)
    if path.exists() or path.suffix == ".toml":
        return path
    bundled = bundled_scenarios()
    if argument in bundled:
        return bundled[argument]
    raise UsageError(f"{argument}: no such scenario file or bundled scenario (bundled: {', '.join(sorted(bundled))})")


def figures_folder(log: Path) -> Path:
    """Where the figures of a log go by default: beside it, in figures/<log name>/."""
    return log.parent / "figures" / log.stem


def _print_variables(path: Path) -> None:
    from fmpy import read_model_description

    md = read_model_description(str(path))
    print(f"{path}  (FMI {md.fmiVersion}, {md.coSimulation.modelIdentifier})")
    print(f"  {'name':<12} {'causality':<11} {'unit':<5} {'start':>6}  description")
    for v in md.modelVariables:
        start = "" if v.start is None else v.start
        print(f"  {v.name:<12} {v.causality:<11} {v.unit or '':<5} {start:>6}  {v.description or ''}")


def command_fmu(args) -> int:
    from fmu_plant.build import build_fmus

    for path in build_fmus(args.out).values():
        _print_variables(path)
    return 0


def _progress(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


COLUMNS = [  # (header, metric key, format)
    ("RMS err [m]", "rms_error_m", "{:.3f}"),
    ("max err [m]", "max_error_m", "{:.3f}"),
    ("RMS byp [m]", "rms_error_bypass_m", "{:.3f}"),
    ("clear [m]", "min_clearance_m", "{:.3f}"),
    ("hit", "collision", "{}"),
    ("in zone [s]", "time_in_danger_zone_s", "{:.2f}"),
    ("detour [m]", "detour_m", "{:.2f}"),
    ("tau [s]", "final_tau_s", "{:.2f}"),
    ("int u1^2", "effort_u1_m2_per_s", "{:.1f}"),
    ("max u1", "max_u1_m_per_s", "{:.2f}"),
    ("max|u2|", "max_abs_u2_rad", "{:.2f}"),
    ("max|du2|", "max_abs_du2_rad_per_s", "{:.1f}"),
]
TIMING = [("ctrl med [us]", 50), ("p99 [us]", 99), ("max [us]", 100)]


def _header(with_timing: bool) -> str:
    cells = [f"{'scenario':<16}", f"{'FMI':>3}"] + [f"{h:>{max(len(h), 6)}}" for h, _, _ in COLUMNS]
    if with_timing:
        cells += [f"{h:>{len(h)}}" for h, _ in TIMING]
    return " ".join(cells)


def _row(name: str, fmi, metrics: dict, controller_ns=None, failed: bool = False) -> str:
    """One row of the metrics table; a failed run (diverged, a block failed) shows FAILED in the
    collision column: its metrics cover only the steps before the failure."""
    cells = [f"{name:<16}", f"{fmi:>3}"]
    for header, key, form in COLUMNS:
        value = metrics[key]
        if key == "collision" and failed:
            text = "FAILED"
        elif isinstance(value, bool):
            text = "yes" if value else "no"
        else:
            text = form.format(value) if math.isfinite(value) else "-"  # no bypass, or no obstacle
        cells.append(f"{text:>{max(len(header), 6)}}")
    if controller_ns is not None:
        import numpy as np

        micros = np.asarray(controller_ns) / 1000.0
        cells += [f"{np.percentile(micros, q):>{len(h)}.1f}" for h, q in TIMING]
    return " ".join(cells)


def _run_one(path: Path, args, out: Path | None) -> tuple[str, str]:
    """Run one scenario (and plot it with --plots); its metrics row and its log path."""
    from cosim.analysis.metrics import compute
    from cosim.loop.scenario import load
    from cosim.loop.run import run

    scenario, text = load(path)
    if args.fmi is not None:
        scenario = dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation, fmi_version=args.fmi))
    if args.schedule is not None:
        scenario = dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation,
                                                                                schedule=args.schedule))
    live = (args.live_host, args.live_port) if args.live else None
    if live is not None and not _loopback(args.live_host):
        _progress(f"warning: --live-host {args.live_host} is not a loopback address: anyone who reaches it "
                  "can watch the run (the server checks no origin and no password)")
    result = run(scenario, text, out or RUNS / f"{scenario.name}.mcap", fmu=args.fmu, progress=_progress, live=live)
    log = result.log  # the signals as written, kept in memory: no need to read the file back
    if args.plots:
        from cosim.analysis.plots import write_figures

        folder = args.plots_dir / scenario.name if args.plots_dir else figures_folder(result.log_path)
        write_figures(log, folder)
        _progress(f"figures: {folder}")
    row = _row(scenario.name, scenario.simulation.fmi_version, compute(log).as_dict(), result.controller_ns)
    return row, str(result.log_path)


def _loopback(host: str) -> bool:
    import ipaddress

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _check_fmu(args) -> None:
    import zipfile

    if args.fmu is None:
        return
    if not args.fmu.is_file():
        raise UsageError(f"--fmu {args.fmu}: no such file")
    try:
        with zipfile.ZipFile(args.fmu) as archive:
            archive.getinfo("modelDescription.xml")
    except (zipfile.BadZipFile, KeyError, OSError):
        raise UsageError(f"--fmu {args.fmu}: is not an FMU (a zip archive with a modelDescription.xml)") from None


def _same_file(a: Path, b: Path) -> bool:
    if a.exists() and b.exists():
        return a.samefile(b)
    return a.resolve() == b.resolve()


def refuse_overwriting(option: str, out: Path, *inputs) -> None:
    """An output path that is one of the command's inputs (log, golden log, scenario, FMU) is
    refused: the command would destroy what it reads, then compare the result with itself."""
    for given in inputs:
        if given is not None and _same_file(Path(out), Path(given)):
            raise UsageError(f"{option} {out}: this is an input of the command; write the output elsewhere")


def command_run(args) -> int:
    if args.scenario is not None and args.scenario.endswith(".ssp"):
        return _run_ssp(args)
    if args.locals:
        raise UsageError("--locals goes with an SSP system (cosim run SYSTEM.ssp)")
    _check_fmu(args)
    if args.plots_dir is not None and not args.plots:
        raise UsageError("--plots-dir goes with --plots")
    if args.live and not 0 <= args.live_port <= 65535:
        raise UsageError(f"--live-port {args.live_port}: must be a port number, 0 to 65535")
    if args.all:
        if args.scenario is not None or args.out is not None:
            raise UsageError("--all runs every bundled scenario: give no SCENARIO and no --out")
        from cosim.loop.scenario import bundled_scenarios

        paths = [path for _, path in sorted(bundled_scenarios().items())]
    else:
        paths = [resolve_scenario(args.scenario or DEFAULT_SCENARIO)]
    if args.out is not None:
        refuse_overwriting("--out", args.out, *paths, args.fmu)
    print(_header(with_timing=True) + "  log")
    for path in paths:
        row, log = _run_one(path, args, args.out)
        print(f"{row}  {log}", flush=True)
    return 0


def _run_ssp(args) -> int:
    """cosim run SYSTEM.ssp: any SSP system of co-simulation FMUs, logged to MCAP."""
    from cosim.ssp.run import run_ssp

    path = Path(args.scenario)
    given = [option for option, used in (("--all", args.all), ("--fmi", args.fmi is not None),
                                         ("--fmu", args.fmu is not None), ("--live", args.live), ("--plots", args.plots),
                                         ("--plots-dir", args.plots_dir is not None))
             if used]
    if given:
        raise UsageError(f"{given[0]} goes with a scenario, not with an SSP system ({path.name})")
    out = args.out or RUNS / f"{path.stem}.mcap"
    refuse_overwriting("--out", out, path)
    result = run_ssp(path, out, schedule=args.schedule or "gauss-seidel", locals=args.locals)
    print(f"{path.name}: {result.n_steps} steps in {result.loop_s:.2f} s  {result.log_path}")
    return 0


def command_export(args) -> int:
    from cosim.export.closed_loop import export
    from cosim.loop.scenario import load

    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out}: is a file; give the folder to write the FMUs and the SSP archive into")
    scenario, text = load(resolve_scenario(args.scenario))
    for kind, path in export(scenario, text, args.out, progress=_progress).items():
        print(f"{kind:<16} {path}")
    return 0


def command_metrics(args) -> int:
    from cosim.log.logfile import read_log
    from cosim.analysis.metrics import compute
    from cosim.loop.scenario import from_record

    rows, failed = [], []
    for path in args.logs:
        log = read_log(path)
        try:
            metrics = compute(log).as_dict()
        except LogError as error:
            raise LogError(f"{path}: {error}") from None
        scenario = from_record(log.metadata["scenario"], str(path))
        fmi = log.metadata.get("versions", {}).get("fmi", "?").split(".")[0]
        error = log.metadata.get("error", {}).get("message")
        if error is not None:
            failed.append(f"cosim: {path}: the run failed: {error}")
        rows.append(f"{_row(scenario.name, fmi, metrics, failed=error is not None)}  {path}")
    print(_header(with_timing=False) + "  log")
    print("\n".join(rows))
    for line in failed:
        print(line, file=sys.stderr)
    return 1 if failed else 0


def _tolerance_options(command) -> None:
    from cosim.analysis.compare import DEFAULT_ATOL, DEFAULT_RTOL

    command.add_argument("--rtol", type=float, default=DEFAULT_RTOL, help=f"relative tolerance (default {DEFAULT_RTOL:g})")
    command.add_argument("--atol", type=float, default=DEFAULT_ATOL, help=f"absolute tolerance (default {DEFAULT_ATOL:g})")
    command.add_argument("--tol", action="append", metavar="TOPIC.FIELD=TOL",
                         help="absolute tolerance of one signal, e.g. /controller.u2=1e-6 (repeatable)")
    command.add_argument("--json", action="store_true", help="print the report as JSON")


def _tolerances(args, golden) -> dict[str, float]:
    """The per-signal tolerances of the options, checked against the golden log (one line if bad)."""
    from cosim.analysis.compare import check_tolerances, parse_tolerances

    try:
        tolerances = parse_tolerances(args.tol)
        check_tolerances(golden, args.rtol, args.atol, tolerances)
    except ValueError as error:
        raise UsageError(str(error)) from None
    return tolerances


def _report(new: Path, golden_path: Path, golden, args) -> int:
    from cosim.analysis.compare import compare, format_report
    from cosim.log.logfile import read_log

    tolerances = _tolerances(args, golden)
    report = compare(read_log(new), golden, rtol=args.rtol, atol=args.atol, tolerances=tolerances)
    print(json.dumps(report.as_dict(), indent=2) if args.json else format_report(report, str(new), str(golden_path)))
    return 0 if report.ok else 1


def _project_log(path: Path):
    """A verified log of this project's scenarios, or a LogError naming the file."""
    from cosim.log.logfile import read_log
    from cosim.analysis.metrics import scenario_of

    log = read_log(path)
    try:
        scenario_of(log)
    except LogError as error:
        raise LogError(f"{path}: {error}") from None
    return log


def command_plot(args) -> int:
    from cosim.analysis.plots import write_figures

    log = _project_log(args.log)
    for path in write_figures(log, args.out or figures_folder(args.log)):
        print(path)
    return 0


def command_layout(args) -> int:
    layout = importlib.resources.files("cosim") / "layout.json"
    if args.out is None:
        sys.stdout.write(layout.read_text())
    else:
        args.out.write_text(layout.read_text())
        print(args.out)
    return 0


def _metres(value) -> str:
    return "-" if value is None else f"{value:.3f} m"  # None: no obstacle in any run


def command_campaign(args) -> int:
    from tqdm import tqdm

    from cosim.campaigns import campaign
    from cosim.loop.scenario import load
    from cosim.loop.run import run
    from fmu_plant.build import cached_fmu

    _check_fmu(args)
    if args.runs < 1:
        raise UsageError(f"--runs {args.runs}: must be at least 1")
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    try:
        varies = [campaign.Vary.parse(v) for v in args.vary or ()]
    except ValueError as error:
        raise UsageError(str(error)) from None
    path = resolve_scenario(args.scenario)
    base, _ = load(path)
    campaign.check_varies(base, varies)  # a bad --vary key or range fails here, in one line
    fmu = args.fmu or cached_fmu(base.simulation.fmi_version, log=_progress)
    out = args.out or RUNS / f"campaign-{base.name}"
    out.mkdir(parents=True, exist_ok=True)
    task_list = campaign.tasks(base, args.runs, args.seed, varies, fmu)
    started = time.perf_counter()
    with tqdm(total=args.runs, unit="run", desc=base.name, file=sys.stderr, disable=args.quiet) as bar:
        if args.dask:
            results, workers = campaign.run_dask(task_list, args.dask, args.workers, bar.update)
        else:
            results, workers = campaign.run_local(task_list, args.workers, bar.update), args.workers
    elapsed = time.perf_counter() - started
    rows, micros = [r for r, _ in results], [m for _, m in results]
    campaign.write_table(rows, out / "runs.csv")
    kept = campaign.worst_runs(rows, args.keep_worst)
    (out / "logs").mkdir(exist_ok=True)
    logs = []
    for index in kept:  # again, with full logging; a run that fails keeps its log with the error
        try:
            scenario, _ = campaign.run_scenario(base, args.seed, index, varies)
        except ScenarioError:
            continue  # its drawn values are invalid: nothing to run, the row says why
        log = out / "logs" / f"run-{index:05d}.mcap"
        try:
            run(scenario, path.read_text(), log, fmu=fmu)
        except (ExecutionError, FmuError):
            pass  # the log is finished, with its `error` record
        logs.append(f"logs/{log.name}")
    data = {"scenario": base.name, "seed": args.seed, "vary": [dataclasses.asdict(v) for v in varies],
            **campaign.summary(rows, micros), "wall_s": round(elapsed, 3), "runs_per_s": round(args.runs / elapsed, 2),
            "workers": workers, "engine": f"dask {args.dask}" if args.dask else "local processes",
            "kept_logs": logs}
    campaign.write_summary(data, out / "summary.json")
    print(f"{base.name}: {args.runs} runs in {elapsed:.1f} s ({args.runs / elapsed:.1f} runs/s, "
          f"{data['engine']}, {workers} worker(s))")
    print(f"  success rate {data['success_rate']:.1%} ({data['collisions']} collisions, {data['failed']} failed runs); "
          f"worst clearance {_metres(data['worst_clearance_m'])}, p5 {_metres(data['p5_clearance_m'])}")
    if data["median_rms_error_m"] is not None:
        print(f"  RMS error median {data['median_rms_error_m']:.3f} m, p95 {data['p95_rms_error_m']:.3f} m; "
              f"controllers {data['ctrl_median_us']:.1f} us/step (median)")
    print(f"  table {out / 'runs.csv'}, summary {out / 'summary.json'}, {len(logs)} logs kept in {out / 'logs'}")
    for row in rows:
        if row["error"]:
            print(f"cosim: run {row['run']} failed: {row['error']}", file=sys.stderr)
    return 1 if data["failed"] else 0


def command_compare(args) -> int:
    from cosim.log.logfile import read_log

    return _report(args.new, args.golden, read_log(args.golden), args)


def command_replay(args) -> int:
    from cosim.analysis.replay import replay_controllers, replay_full
    from cosim.loop.scenario import load

    _check_fmu(args)
    golden = _project_log(args.log)  # an unreadable log, or another program's, fails here in one line
    _tolerances(args, golden)  # bad tolerances fail before the replay runs
    scenario = load(args.scenario)[0] if args.scenario else None
    out = args.out or RUNS / f"{args.log.stem}.replay.mcap"
    refuse_overwriting("--out", out, args.log, args.scenario, args.fmu)
    if args.controllers_only:
        replay_controllers(golden, out, scenario, origin=str(args.log))
    else:
        replay_full(golden, out, scenario, fmu=args.fmu, origin=str(args.log))
    return _report(out, args.log, golden, args)


def command_recover(args) -> int:
    from cosim.log.logfile import recover

    refuse_overwriting("OUT", args.out, args.broken)
    count, skipped = recover(args.broken, args.out)
    print(f"{args.out}: {count} messages recovered from {args.broken}")
    for start, end, why in skipped:
        print(f"  skipped bytes {start} to {end} ({end - start} bytes): {why}")
    return 0


def parser() -> argparse.ArgumentParser:
    root = argparse.ArgumentParser(prog="cosim", description="Dubins car co-simulation (Join & Fliess, ICSC 2025)")
    root.add_argument("--version", action="version", version=f"%(prog)s {project_version()}")
    commands = root.add_subparsers(dest="command", required=True)

    fmu = commands.add_parser("fmu", help="build the plant FMUs (FMI 2.0 and 3.0) and print their variables")
    fmu.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})")
    fmu.set_defaults(handler=command_fmu)

    run_ = commands.add_parser("run", help="run a scenario, or an SSP system of FMUs, and write its MCAP log")
    run_.add_argument("scenario", nargs="?", metavar="SCENARIO|SYSTEM.ssp",
                      help=f"scenario TOML file, or the name of a bundled one (default: {DEFAULT_SCENARIO}); "
                           "or an SSP archive, run at its default experiment")
    run_.add_argument("--all", action="store_true", help="run every bundled scenario (scenarios/)")
    run_.add_argument("--fmi", type=int, choices=(2, 3), help="FMI version of the plant FMU (default: the scenario's)")
    run_.add_argument("--schedule", choices=("gauss-seidel", "jacobi"),
                      help="the master's schedule (default: the scenario's, gauss-seidel unless it says)")
    run_.add_argument("--out", type=Path, help="log file (default: runs/<scenario or system>.mcap)")
    run_.add_argument("--locals", action="store_true", help="SSP systems: log every local variable of every FMU too")
    run_.add_argument("--fmu", type=Path, help=FMU_HELP)
    run_.add_argument("--live", action="store_true",
                      help="stream the run to Foxglove over WebSocket, paced to real time (default: nothing listens)")
    run_.add_argument("--live-host", default="127.0.0.1", help="address the live server binds (default: 127.0.0.1)")
    run_.add_argument("--live-port", type=int, default=8765, help="port of the live server (default: 8765)")
    run_.add_argument("--plots", action="store_true",
                      help="also write the paper's figures, beside each log in figures/<log name>/")
    run_.add_argument("--plots-dir", type=Path, metavar="DIR", help="with --plots: write them into DIR/<scenario>/ instead")
    run_.set_defaults(handler=command_run)

    export_ = commands.add_parser("export", help="write a scenario's controller FMUs (FMI 2.0, 3.0) and its closed "
                                                 "loop as an SSP archive")
    export_.add_argument("scenario", help="scenario TOML file, or the name of a bundled one")
    export_.add_argument("--out", type=Path, required=True, metavar="DIR", help="folder to write into")
    export_.set_defaults(handler=command_export)

    metrics = commands.add_parser("metrics", help="print the metrics of run logs (docs/algorithms.md section 8)")
    metrics.add_argument("logs", nargs="+", type=Path, metavar="LOG")
    metrics.set_defaults(handler=command_metrics)

    plot = commands.add_parser("plot", help="write the paper's figures of a log as PNG")
    plot.add_argument("log", type=Path, metavar="LOG")
    plot.add_argument("-o", "--out", type=Path, help="folder (default: figures/<log name>/ beside the log)")
    plot.set_defaults(handler=command_plot)

    layout = commands.add_parser("layout", help="write the Foxglove layout of the logs (import it in Foxglove)")
    layout.add_argument("-o", "--out", type=Path, help="file to write (default: print it)")
    layout.set_defaults(handler=command_layout)

    campaign_ = commands.add_parser("campaign", help="Monte Carlo runs of a scenario over seeds and value ranges")
    campaign_.add_argument("scenario", help="scenario TOML file, or the name of a bundled one")
    campaign_.add_argument("--runs", type=int, default=100, help="number of runs (default 100)")
    campaign_.add_argument("--vary", action="append", metavar="KEY=LOW:HIGH",
                           help="draw a scenario value uniformly, e.g. obstacles.0.radius_m=0.5:1.5 (repeatable)")
    campaign_.add_argument("--workers", type=int, default=1, help="local worker processes, or Dask workers (default 1)")
    campaign_.add_argument("--dask", metavar="ADDRESS", help="run on a Dask scheduler at ADDRESS, or 'local'")
    campaign_.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    campaign_.add_argument("--keep-worst", type=int, default=3, help="logs kept for the N worst runs (default 3)")
    campaign_.add_argument("--out", type=Path, help="folder (default: runs/campaign-<scenario>)")
    campaign_.add_argument("--fmu", type=Path, help=FMU_HELP)
    campaign_.add_argument("--quiet", action="store_true", help="no progress bar")
    campaign_.set_defaults(handler=command_campaign)

    compare_ = commands.add_parser("compare", help="compare a log with a golden log, signal by signal")
    compare_.add_argument("new", type=Path, metavar="NEW")
    compare_.add_argument("golden", type=Path, metavar="GOLDEN")
    _tolerance_options(compare_)
    compare_.set_defaults(handler=command_compare)

    replay = commands.add_parser("replay", help="re-run the scenario embedded in a log and compare with the log")
    replay.add_argument("log", type=Path, metavar="LOG")
    replay.add_argument("--controllers-only", action="store_true",
                        help="feed the logged plant outputs to fresh controller blocks, with no FMU")
    replay.add_argument("--scenario", type=Path, help="use this scenario instead of the one in the log")
    replay.add_argument("--out", type=Path, help="the replayed log (default: runs/<log>.replay.mcap)")
    replay.add_argument("--fmu", type=Path, help=FMU_HELP)
    _tolerance_options(replay)
    replay.set_defaults(handler=command_replay)

    recover_ = commands.add_parser("recover", help="turn the file left by a killed run into a valid, indexed MCAP")
    recover_.add_argument("broken", type=Path, metavar="BROKEN")
    recover_.add_argument("out", type=Path, metavar="OUT")
    recover_.set_defaults(handler=command_recover)
    return root


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.handler(args)
    except (ScenarioError, SspError, UsageError, LogError, MissingExtra) as error:
        print(f"cosim: {error}", file=sys.stderr)
        return 2
    except (ExecutionError, FmuError, BuildError, LogWriteError) as error:
        print(f"cosim: {error}", file=sys.stderr)
        return 1
    except OSError as error:  # a file that cannot be written, a port in use, ...
        print(f"cosim: {error.strerror or error}: {error.filename or ''}".rstrip(": "), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
