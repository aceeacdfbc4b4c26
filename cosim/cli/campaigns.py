"""`cosim campaign`: Monte Carlo runs of a scenario."""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

from cosim.cli import EXIT_CODES, Terminated, add_command
from cosim.cli.checks import check_plant_fmu, load_scenario, out_folder
from cosim.cli.runs import FMU_HELP, RUNS, progress
from cosim.errors import FmuError, ScenarioError, UsageError
from cosim.master.execution import ExecutionError

OUTPUTS = ("runs.csv", "summary.json")  # a campaign's files in its folder, beside logs/run-NNNNN.mcap


def _earlier_outputs(out: Path) -> list[Path]:
    """What an earlier campaign wrote into the folder."""
    found = [out / name for name in OUTPUTS if (out / name).exists()]
    return found + sorted((out / "logs").glob("run-*.mcap")) if (out / "logs").is_dir() else found


def _prepare(out: Path, overwrite: bool) -> None:
    """The folder for this campaign: refused if it holds another campaign's output, unless
    --overwrite, which removes what that campaign wrote (and nothing else)."""
    earlier = _earlier_outputs(out)
    if earlier and not overwrite:
        raise UsageError(f"--out {out}: holds the output of another campaign ({earlier[0].name}, ...); "
                         "give another folder, or --overwrite to replace it")
    for path in earlier:
        path.unlink()


def _metres(value) -> str:
    return "-" if value is None else f"{value:.3f} m"  # None: no obstacle in any run


def _engine(args, base) -> str:
    """The engine the runs go on: native where it applies, unless --engine master; one line on
    stderr where native was asked for (or is the default) and does not apply."""
    from cosim.native.engine import not_native

    if args.controllers is not None:
        if args.engine == "native":
            raise UsageError("--controllers goes with --engine master (the native engine runs the C controllers)")
        return "master"
    if args.engine == "master":
        return "master"
    reason = not_native(base, fmu_given=args.fmu is not None)
    if reason is None:
        return "native"
    if args.engine == "native":
        raise UsageError(f"--engine native: {reason}")
    progress(f"campaign: {reason}: the runs go on the master")
    return "master"


def _chunk(engine: str, runs: int, workers: int) -> int:
    """Runs per task: native runs cost about a millisecond, so many go together; a master run
    costs tens of milliseconds. Small enough that --until-bound stops near its run."""
    per_task = 64 if engine == "native" else 4
    return max(1, min(per_task, runs // (8 * workers) or 1))


def rounded_up(value: float, digits: int = 3) -> str:
    """A bound shown with `digits` significant digits, rounded up: what it says stays true."""
    if not value > 0.0:
        return f"{value:g}"
    scale = 10.0 ** (math.floor(math.log10(value)) - digits + 1)
    return f"{math.ceil(value / scale - 1e-9) * scale:.{digits}g}"


def _verdict(tally) -> str:
    if not tally.completed:
        return "no completed run: no bound"
    bound = rounded_up(tally.bound())
    completed = f"{tally.completed:,}".replace(",", " ")  # 13 000
    return (f"collision probability <= {bound} (95 %), {tally.collisions} collisions in {completed} completed "
            "runs" + (f" ({tally.failed} failed runs not counted)" if tally.failed else ""))


def command_campaign(args) -> int:
    from cosim.campaigns import campaign
    from cosim.campaigns.bounds import runs_for_bound

    if args.runs < 1:
        raise UsageError(f"--runs {args.runs}: must be at least 1")
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    if args.keep_worst < 0:
        raise UsageError(f"--keep-worst {args.keep_worst}: must be 0 or more")
    if args.until_bound is not None and not 0.0 < args.until_bound < 1.0:
        raise UsageError(f"--until-bound {args.until_bound}: must be a probability in (0, 1)")
    try:
        varies = [campaign.Vary.parse(v) for v in args.vary or ()]
    except ValueError as error:
        raise UsageError(str(error)) from None
    fmi = check_plant_fmu("--fmu", args.fmu, None) if args.fmu is not None else None
    path, base, text = load_scenario(args.scenario, fmi)
    campaign.check_varies(base, varies)  # a bad --vary key or range fails here, in one line
    out = out_folder("--out", args.out or RUNS / f"campaign-{base.name}")
    _prepare(out, args.overwrite)
    if args.dask:
        from cosim.errors import require

        require("dask.distributed", "dask", "--dask")
    engine = _engine(args, base)
    from tqdm import tqdm

    from cosim.loop.run import run
    from fmu_plant.build import cached_fmu

    fmu = args.fmu or cached_fmu(base.simulation.fmi_version, log=progress)
    if engine == "native":
        from cosim.native.build import cached_library

        cached_library(log=progress)  # built once here, not by every worker at once
    controller_fmu = None
    if engine == "master" and args.controllers == "native":
        from cosim.loop.native import check
        from cosim.native.fmu import cached_fmu as cached_controller_fmu

        check(base, "--controllers native")
        controller_fmu = str(cached_controller_fmu(base, base.simulation.fmi_version, log=progress))
    plan = campaign.Plan(campaign.plain(campaign.to_dict(base)), args.seed, tuple(varies), engine,
                         str(fmu) if engine == "master" else None, controller_fmu)
    chunk = _chunk(engine, args.runs, args.workers)
    out.mkdir(parents=True, exist_ok=True)
    table = campaign.Table(out / "runs.csv", campaign.columns(plan))
    tally = campaign.Tally(args.keep_worst)
    stop_at, ended = args.runs, f"--runs {args.runs} reached"
    needed: dict[int, int] = {}  # completed runs needed for the bound, by collisions so far
    started = time.perf_counter()
    interrupted, results = None, None
    try:
        if args.dask:
            results = campaign.run_dask(plan, range(args.runs), args.dask, args.workers, chunk)
            workers = next(results)
        else:
            results, workers = campaign.run_local(plan, range(args.runs), args.workers, chunk), args.workers
        with tqdm(total=args.runs, unit="run", desc=base.name, file=sys.stderr, disable=args.quiet) as bar:
            for row, timing in results:
                table.add(row)
                tally.add(row, timing, base.n_steps + 1)
                bar.update(1)
                if tally.runs % 100 == 0 or tally.runs == args.runs:
                    bar.set_postfix_str(f"{tally.runs / (time.perf_counter() - started):.0f} runs/s, "
                                        f"bound {rounded_up(tally.bound(), 2)}", refresh=False)
                if args.until_bound is not None:
                    if tally.collisions not in needed:
                        needed[tally.collisions] = runs_for_bound(tally.collisions, args.until_bound, cap=args.runs)
                    stop_at = min(args.runs, needed[tally.collisions] + tally.failed)
                if tally.runs >= stop_at and stop_at < args.runs:  # (at --runs, the runs end: the workers exit)
                    ended = f"the bound fell below {args.until_bound:g} after {tally.runs} runs"
                    results.close()
                    break
    except (KeyboardInterrupt, Terminated) as stop:  # the runs done so far keep their rows and summary
        interrupted, ended = stop, f"{'interrupted' if isinstance(stop, KeyboardInterrupt) else 'terminated'} " \
                                   f"after {tally.runs} runs"
        if results is not None:
            results.close()  # the workers stop
    finally:
        table.close()
        campaign.release()  # the runs made in this process: their FMU instances and extracted files
    elapsed = time.perf_counter() - started
    if args.until_bound is not None and tally.runs == args.runs and tally.bound() >= args.until_bound:
        ended = f"--runs {args.runs} reached before the bound fell below {args.until_bound:g}"
    logs = []
    for index in [] if interrupted else tally.kept():  # again, in the master with full logging
        try:
            scenario, _ = campaign.run_scenario(base, args.seed, index, varies)
        except ScenarioError:
            continue  # its drawn values are invalid: nothing to run, the row says why
        log = out / "logs" / f"run-{index:05d}.mcap"
        try:
            run(scenario, text, log, fmu=fmu)
        except (ExecutionError, FmuError):
            pass  # the log is finished, with its `error` record
        logs.append(f"logs/{log.name}")
    data = {"scenario": base.name, "seed": args.seed, "vary": [dataclasses.asdict(v) for v in varies],
            **tally.summary(), "ended": ended, "wall_s": round(elapsed, 3),
            "runs_per_s": round(tally.runs / elapsed, 2), "engine": engine,
            "where": f"dask {args.dask}" if args.dask else "local processes", "workers": workers, "kept_logs": logs}
    campaign.write_summary(data, out / "summary.json")
    where = f"Dask ({args.dask})" if args.dask else "local"
    print(f"{base.name}: {tally.runs} runs in {elapsed:.1f} s ({tally.runs / elapsed:.0f} runs/s), {engine} engine, "
          f"{workers} {where} worker{'s' if workers != 1 else ''}")
    print(f"  {_verdict(tally)}")
    print(f"  success rate {data['success_rate']:.1%} ({data['collisions']} collisions, {data['failed']} failed runs); "
          f"worst clearance {_metres(data['worst_clearance_m'])}, p5 {_metres(data['p5_clearance_m'])}")
    if data["median_rms_error_m"] is not None:
        print(f"  RMS error median {data['median_rms_error_m']:.3f} m, p95 {data['p95_rms_error_m']:.3f} m")
    print(f"  ended: {ended}")
    print(f"  table    {out / 'runs.csv'}")
    print(f"  summary  {out / 'summary.json'}")
    print(f"  logs     {out / 'logs'} ({len(logs)} kept)")
    if tally.failed:
        for r in campaign.read_table(out / "runs.csv"):
            if r["error"]:
                print(f"cosim: run {r['run']} failed: {r['error']}", file=sys.stderr)
    if interrupted is not None:
        raise interrupted
    return 1 if tally.failed else 0


def add_commands(commands) -> None:
    from cosim.loop.scenario import number_paths

    campaign = add_command(
        commands, "campaign", "Monte Carlo runs of a scenario over seeds and value ranges",
        "Run i draws its disturbance and noise seeds and its --vary values from (campaign seed, i) alone, so the "
        "table is the same with any number of workers, locally or on Dask. DIR/runs.csv holds one row of metrics "
        "per run, DIR/summary.json the summary; the failed and the worst runs are run again with full logs into "
        "DIR/logs/ (docs/campaigns.md).",
        "cosim campaign mfpc_perturbed --runs 1000 --workers 2 --vary obstacles.0.radius_m=0.5:1.5",
        EXIT_CODES["campaign"], command_campaign)
    campaign.add_argument("scenario", metavar="SCENARIO", help="scenario file or bundled name")
    campaign.add_argument("--runs", type=int, default=100, metavar="N", help="number of runs (default 100)")
    campaign.add_argument("--vary", action="append", metavar="KEY=LO:HI",
                          help="draw a scenario value uniformly in [LO, HI] (repeatable); KEY is one of: "
                               + ", ".join(number_paths()))
    campaign.add_argument("--workers", type=int, default=1, metavar="N",
                          help="local worker processes, or Dask workers (default 1)")
    campaign.add_argument("--dask", metavar="ADDRESS", help="run on the Dask scheduler at ADDRESS, or 'local'")
    campaign.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed (default 0)")
    campaign.add_argument("--keep-worst", type=int, default=3, metavar="N", help="logs kept for the N worst runs "
                                                                                 "(default 3)")
    campaign.add_argument("-o", "--out", type=Path, metavar="DIR", help="folder (default: runs/campaign-<scenario>)")
    campaign.add_argument("--overwrite", action="store_true",
                          help="replace the output of an earlier campaign in the folder (refused without it)")
    campaign.add_argument("--fmu", type=Path, metavar="FILE", help=FMU_HELP)
    campaign.add_argument("--engine", choices=("native", "master"),
                          help="native: each run's closed loop compiled (the plant's model and the C controllers), "
                               "the default where it applies (every controller but NMPC, the bundled plant); master: "
                               "the co-simulation master with the Python controllers and the plant FMU")
    campaign.add_argument("--controllers", choices=("python", "native"),
                          help="with the master engine: the Python blocks (default) or the native controller FMU "
                               "(given alone, it chooses the master engine)")
    campaign.add_argument("--until-bound", type=float, metavar="P",
                          help="stop once the exact 95 %% upper bound on the collision probability is below P "
                               "(at most --runs runs)")
    campaign.add_argument("--quiet", action="store_true", help="no progress bar")
