"""`cosim metrics`, `plot`, `layout`, `compare`, `replay`, `recover`: what reads logs."""

from __future__ import annotations

import importlib.resources
import json
import sys
from pathlib import Path

from cosim.cli import EXIT_CODES, add_command
from cosim.cli.checks import check_plant_fmu, load_scenario, out_file, out_folder
from cosim.cli.runs import FMU_HELP, RUNS, _table_options, figures_folder
from cosim.cli.table import Table, result, row
from cosim.errors import LogError, UsageError


def _project_log(path: Path):
    """A verified log of this project's scenarios, or a LogError naming the file."""
    from cosim.analysis.metrics import scenario_of
    from cosim.log.logfile import read_log

    log = read_log(path)
    try:
        scenario_of(log)
    except LogError as error:
        raise LogError(f"{path}: {error}") from None
    return log


# -- cosim metrics ----------------------------------------------------------------------------


def command_metrics(args) -> int:
    """A row for every log that can be read; one line on stderr for each that cannot, and for
    each failed or incomplete run."""
    from cosim.analysis.metrics import compute, incomplete
    from cosim.log.logfile import read_log
    from cosim.loop.scenario import from_record

    rows, problems = [], []
    for path in args.logs:
        try:
            log = read_log(path)
            if "ssp" in log.metadata:
                raise LogError(f"{path}: is the log of an SSP system ({log.metadata['ssp'].get('file', '?')}), "
                               "not of a scenario: it has no scenario metrics")
            metrics = compute(log).as_dict()
        except LogError as error:
            text = str(error)
            problems.append(f"cosim: {text if text.startswith(str(path)) else f'{path}: {text}'}")
            continue
        scenario = from_record(log.metadata["scenario"], str(path))
        failed = log.metadata.get("error", {}).get("message")
        short = incomplete(log)
        if failed is not None:
            problems.append(f"cosim: {path}: the run failed: {failed}")
        if short is not None:
            problems.append(f"cosim: {path}: INCOMPLETE: {short}")
        fmi = log.metadata.get("versions", {}).get("fmi", "").split(".")[0]
        fmi = int(fmi) if fmi.isdigit() else None
        rows.append(row(scenario.name, fmi, metrics, result(metrics, failed is not None, short is not None), str(path)))
    if rows:
        table = Table(args.format, args.wide, [r["scenario"] for r in rows], timing=False)
        table.header()
        for r in rows:
            table.add(r)
        table.end()
    for line in problems:
        print(line, file=sys.stderr)
    if not rows:
        return 2  # nothing could be read: bad input
    return 1 if problems else 0


# -- cosim plot, cosim layout ---------------------------------------------------------------


def command_plot(args) -> int:
    folder = out_folder("--out", args.out or figures_folder(args.log))
    log = _project_log(args.log)
    from cosim.analysis.plots import write_figures

    for path in write_figures(log, folder):
        print(path)
    return 0


def command_layout(args) -> int:
    layout = importlib.resources.files("cosim") / "layout.json"
    if args.out is None:
        sys.stdout.write(layout.read_text())
    else:
        out_file("--out", args.out).write_text(layout.read_text())
        print(args.out)
    return 0


# -- cosim compare, cosim replay ------------------------------------------------------------


def _tolerance_options(command) -> None:
    from cosim.analysis.compare import DEFAULT_ATOL, DEFAULT_RTOL

    command.add_argument("--rtol", type=float, default=DEFAULT_RTOL, metavar="R",
                         help=f"relative tolerance (default {DEFAULT_RTOL:g})")
    command.add_argument("--atol", type=float, default=DEFAULT_ATOL, metavar="A",
                         help=f"absolute tolerance (default {DEFAULT_ATOL:g})")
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


def _report(new_path: Path, new, golden_path: Path, golden, tolerances, args) -> int:
    """Print the comparison, its first line saying if either log is incomplete; the exit code."""
    from cosim.analysis.compare import compare, format_report
    from cosim.analysis.metrics import incomplete

    report = compare(new, golden, rtol=args.rtol, atol=args.atol, tolerances=tolerances)
    short = {name: incomplete(log) for name, log in ((str(new_path), new), (str(golden_path), golden))}
    short = {name: why for name, why in short.items() if why is not None}
    if args.json:
        print(json.dumps({"incomplete": short, **report.as_dict()}, indent=2))
    else:
        for name, why in short.items():
            print(f"INCOMPLETE: {name}: {why}")
        print(format_report(report, str(new_path), str(golden_path)))
    return 0 if report.ok and not short else 1


def command_compare(args) -> int:
    from cosim.log.logfile import read_log

    golden, new = read_log(args.golden), read_log(args.new)
    return _report(args.new, new, args.golden, golden, _tolerances(args, golden), args)


def command_replay(args) -> int:
    from cosim.analysis.replay import replay_controllers, replay_full
    from cosim.log.logfile import read_log

    if args.fmu is not None:
        check_plant_fmu("--fmu", args.fmu, None)
    golden = _project_log(args.log)  # an unreadable log, or another program's, fails here in one line
    tolerances = _tolerances(args, golden)  # bad tolerances fail before the replay runs
    scenario = load_scenario(str(args.scenario))[1] if args.scenario else None
    out = out_file("--out", args.out or RUNS / f"{args.log.stem}.replay.mcap", inputs=(args.log, args.scenario, args.fmu))
    if args.controllers_only:
        from cosim.analysis.metrics import incomplete, span

        if incomplete(golden) is not None:  # feed what the log holds: up to its last step
            import dataclasses

            from cosim.loop.scenario import from_record

            scenario = scenario or from_record(golden.metadata["scenario"], str(args.log))
            end, _, _ = span(golden)
            scenario = dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation,
                                                                                    stop_time_s=end))
        replay_controllers(golden, out, scenario, origin=str(args.log))
    else:
        replay_full(golden, out, scenario, fmu=args.fmu, origin=str(args.log))
    return _report(out, read_log(out), args.log, golden, tolerances, args)


# -- cosim recover --------------------------------------------------------------------------


def command_recover(args) -> int:
    from cosim.log.logfile import recover

    if not args.broken.is_file():
        raise UsageError(f"{args.broken}: no such file")
    out_file("OUT", args.out, inputs=(args.broken,))
    done = recover(args.broken, args.out)
    print(f"{args.out}: {done.messages} messages recovered from {args.broken}")
    if done.cut_at_s is not None:
        print(f"  the run ends at t = {done.cut_at_s:.2f} s (cut while writing: the file has no end)")
    for start, end, why in done.skipped:
        print(f"  skipped bytes {start} to {end} ({end - start} bytes): {why}")
    return 0


# -- the parsers -----------------------------------------------------------------------------


def add_commands(commands) -> None:
    metrics = add_command(
        commands, "metrics", "print the metrics of run logs, one row per log",
        "The metrics of docs/metrics.md, from each log's true positions. A log that cannot be read is one line on "
        "stderr and the others still get their rows; a log that ends before its stop time is INCOMPLETE.",
        "cosim metrics runs/*.mcap --wide", EXIT_CODES["read"], command_metrics)
    metrics.add_argument("logs", nargs="+", type=Path, metavar="LOG")
    _table_options(metrics)

    plot = add_command(
        commands, "plot", "write the paper's figures of a log as PNG files",
        "x(t), y(t), the path in the plane with obstacles and danger zones, u1, u2 and p, each titled with the "
        "scenario's name.",
        "cosim plot runs/heol_nominal.mcap -o figures/", EXIT_CODES["write"], command_plot)
    plot.add_argument("log", type=Path, metavar="LOG")
    plot.add_argument("-o", "--out", type=Path, metavar="DIR", help="folder (default: figures/<log name>/ beside the log)")

    layout = add_command(
        commands, "layout", "write the Foxglove layout of the logs",
        "Import it in Foxglove (the layout menu, Import from file) after opening a log (docs/foxglove.md).",
        "cosim layout -o layout.json", EXIT_CODES["write"], command_layout)
    layout.add_argument("-o", "--out", type=Path, metavar="FILE", help="file to write (default: print it)")

    compare = add_command(
        commands, "compare", "compare a log with a golden log, signal by signal",
        "The structure first (channels, fields, message counts, log times), then every value: a number is within "
        "tolerance where |new - golden| <= atol + rtol |golden|, strings must be equal; the scene topics leaf by "
        "leaf. It prints the first divergence and every signal's largest error (docs/regression.md).",
        "cosim compare runs/heol_nominal.mcap logs/golden/heol_nominal.mcap", EXIT_CODES["compare"], command_compare)
    compare.add_argument("new", type=Path, metavar="NEW")
    compare.add_argument("golden", type=Path, metavar="GOLDEN")
    _tolerance_options(compare)

    replay = add_command(
        commands, "replay", "run the scenario a log holds again and compare the result with the log",
        "With --controllers-only the logged plant outputs feed fresh controller blocks (no FMU): a regression "
        "test of the controllers alone.",
        "cosim replay logs/golden/heol_nominal.mcap --controllers-only", EXIT_CODES["compare"], command_replay)
    replay.add_argument("log", type=Path, metavar="LOG")
    replay.add_argument("--controllers-only", action="store_true",
                        help="feed the logged plant outputs to fresh controller blocks, with no FMU")
    replay.add_argument("--scenario", metavar="SCENARIO", help="use this scenario instead of the one in the log")
    replay.add_argument("-o", "--out", type=Path, metavar="FILE", help="the replayed log (default: "
                                                                      "runs/<log>.replay.mcap)")
    replay.add_argument("--fmu", type=Path, metavar="FILE", help=FMU_HELP)
    _tolerance_options(replay)

    recover = add_command(
        commands, "recover", "turn the file a killed run left into a valid, indexed MCAP log",
        "A killed run leaves its log under a hidden partial name beside the target (cosim run names them). "
        "recover keeps every intact record, skips damaged ones and says where the run was cut.",
        "cosim recover runs/.heol_nominal.mcap.1234-ab12cd34.partial recovered.mcap", EXIT_CODES["write"],
        command_recover)
    recover.add_argument("broken", type=Path, metavar="BROKEN")
    recover.add_argument("out", type=Path, metavar="OUT")
