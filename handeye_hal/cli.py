"""The ``handeye`` command line.

Sub-commands of the core: ``run``, ``list``, ``check``. Plug-in distributions add their
own (``fmu``, ``valve``, ``bench`` ...) through the ``handeye_hal.commands`` entry-point
group: each entry point is a function ``register(subparsers)`` that adds a parser whose
``func`` default takes the parsed arguments and returns an exit code.

Bad input exits with status 2 and a one-line message; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import difflib
import importlib.metadata
import json
import logging
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from handeye_hal import __version__
from handeye_hal.errors import ConfigError, HandeyeError, PluginNotFoundError
from handeye_hal.registry import GROUPS, default_registry

__all__ = ["main"]

COMMANDS_GROUP = "handeye_hal.commands"

log = logging.getLogger(__name__)


def _cmd_run(args: argparse.Namespace) -> int:
    from handeye_hal.runner import run_scenario
    from handeye_hal.scenario import load_scenario

    overrides = [*args.set, *(["recording.mcap=true"] if args.mcap else []),
                 *([f'recording.live="{args.live}"'] if args.live else [])]
    scenario = load_scenario(args.scenario, overrides, seed=args.seed)
    if args.out is not None and not args.out.strip():
        raise ConfigError("--out: expected a run directory, got an empty string")
    if args.out is None:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{scenario.name}-{stamp}"
    else:
        out = Path(args.out)
    learned = None if args.learned is None else Path(args.learned)
    args.run_directory = out  # where a crash report goes
    result = run_scenario(scenario, out, realtime=True if args.realtime else None,
                          progress=not args.no_progress, learned=learned)
    print(f"{result.status}: {result.ticks} ticks, {result.sim_time:.3f} s simulated in "
          f"{result.wall_time:.2f} s wall ({result.overruns} overruns)")
    extra = "".join(f", {name}" for name in ("learned/", "run.mcap", "can.log", "data/")
                    if (result.directory / name.rstrip("/")).exists())
    print(f"outputs in {result.directory}/ (metrics.json, log.csv, plots/, manifest.json"
          f"{extra})")
    if result.metrics:
        print(json.dumps(result.metrics, indent=2))
    return result.exit_code


def _cmd_export_mcap(args: argparse.Namespace) -> int:
    from handeye_hal.mcap_export import export_mcap

    path = export_mcap(args.run, args.out)
    print(f"wrote {path}")
    return 0


def _cmd_metrics(args: argparse.Namespace) -> int:
    from handeye_hal.rescore import rescore

    metrics = rescore(args.run, write=not args.dry_run, plots=args.plots)
    print(json.dumps({k: (v if math.isfinite(v) else None) for k, v in metrics.items()},
                     indent=2))
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from handeye_hal.stopping import terminate_raises
    from handeye_hal.sweep.engine import SweepStopped, run_sweep, sweep_client
    from handeye_hal.sweep.report import classify, write_report
    from handeye_hal.sweep.spec import load_sweep

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: expected at least one worker, got {args.workers}")
    spec = load_sweep(args.sweep, out=args.out, seeds=args.seeds)
    points = spec.points(progress=not args.no_progress)  # every point valid before any runs
    print(f"sweep of {spec.scenario.name}: {len(points)} runs into {spec.out}/")
    stopped: int | None = None
    with terminate_raises():  # SIGTERM, SIGHUP, SIGQUIT stop it as Ctrl-C does
        try:
            results = run_sweep(spec, lambda: sweep_client(args.scheduler, args.workers),
                                progress=not args.no_progress)
        except SweepStopped as exc:
            results, stopped = exc.results, exc.signum
            print(f"handeye: {exc}; the points that ran are kept, and the same command "
                  "resumes the sweep", file=sys.stderr)
    written = write_report(spec, results)
    results = classify(spec, results)
    done = sum(row.get("status") == "completed" for _, row in results)
    skipped = sum(bool(row.get("skipped")) for _, row in results)
    print(f"{done} of {len(results)} completed ({skipped} already were); "
          f"{', '.join(str(p) for p in written[:2])}")
    for point, row in results:
        if row.get("status") != "completed":
            print(f"  {point.name}: {row.get('status')} {row.get('error', '')}")
    if stopped is not None:
        return 128 + stopped
    diverged = sum(row.get("status") == "diverged" for _, row in results)
    return 0 if done + diverged == len(results) else 1  # a diverged run is a result


def _cmd_check_run(args: argparse.Namespace) -> int:
    from handeye_hal.runcheck import check_run

    result = check_run(args.run)
    print("\n".join(result.lines()))
    return 0 if result.state == "completed" and result.consistent else 1


def _cmd_list_runs(args: argparse.Namespace) -> int:
    from handeye_hal.runcheck import check_run, find_runs

    for directory in find_runs(args.root):
        try:
            result = check_run(directory)
        except HandeyeError as exc:
            print(f"{'unreadable':12s} {directory}  ({exc})")
            continue
        print(f"{result.state:12s} {result.rows:8d} rows  {result.scenario:28s} {directory}")
    return 0


def _cmd_list(args: argparse.Namespace) -> int:
    for kind in GROUPS:
        plugins = default_registry.plugins(kind)
        print(f"{kind}:")
        if not plugins:
            print("  (none)")
        for name in sorted(plugins):
            info = plugins[name]
            print(f"  {name:<20} {info.distribution:<22} {info.target}")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from handeye_hal.testing.conformance import check_plugin

    kinds = [args.kind] if args.kind else [i.kind for i in default_registry.find_kind(args.name)]
    if not kinds:
        every = sorted({n for kind in GROUPS for n in default_registry.plugins(kind)})
        close = difflib.get_close_matches(args.name, every, n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise PluginNotFoundError(f"no plug-in named {args.name!r}{hint} "
                                  "(`handeye list` shows all)")
    failed = 0
    for kind in kinds:
        report = check_plugin(kind, args.name)
        for check, problem in report.results:
            mark = "ok  " if problem is None else "FAIL"
            print(f"{mark} {check}" + (f"\n     {problem}" if problem else ""))
        print(f"{report.subject}: {'conforms' if report.ok else 'DOES NOT CONFORM'} "
              f"({len(report.results) - len(report.problems)}/{len(report.results)} checks)")
        failed += not report.ok
    return 1 if failed else 0



def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="handeye",
        description="Simulate, drive and test hand-eye robot rigs from scenario files.",
    )
    parser.add_argument("--version", action="version", version=f"handeye-hal {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress messages")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    run = sub.add_parser("run", help="run a scenario and write its run directory",
                         description="Run a scenario file; outputs go to a run directory.")
    run.add_argument("scenario", type=Path, help="scenario TOML file")
    run.add_argument("--out", help="run directory (default runs/<name>-<timestamp>)")
    run.add_argument("--seed", type=int, help="replace the scenario's seed")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario value, e.g. --set plant.joints=3 "
                          "(VALUE is TOML; repeatable)")
    run.add_argument("--realtime", action="store_true", help="pace the loop to wall-clock time")
    run.add_argument("--mcap", action="store_true",
                     help="also write run.mcap (signals, frames, poses; extra `recording`)")
    run.add_argument("--live", nargs="?", const="127.0.0.1:8765", metavar="HOST:PORT",
                     help="stream run.mcap's channels live for Foxglove (WebSocket, default "
                          "127.0.0.1:8765; extra `live`)")
    run.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    run.add_argument("--learned", metavar="DIR",
                     help="start the controller from a learned state an earlier run saved "
                          "(its learned/ directory)")
    run.set_defaults(func=_cmd_run)

    metrics = sub.add_parser("metrics", help="compute a finished run's metrics again",
                             description="Recompute metrics.json of a run directory from its "
                                         "log and config.toml (the same numbers as the run).")
    metrics.add_argument("run", type=Path, help="run directory")
    metrics.add_argument("--plots", action="store_true", help="draw plots/ again too")
    metrics.add_argument("--dry-run", action="store_true",
                         help="print the metrics without replacing metrics.json")
    metrics.set_defaults(func=_cmd_metrics)

    sweep = sub.add_parser("sweep", help="run a sweep of seeds and parameters on Dask",
                           description="Run every point of a sweep file (a scenario, seeds "
                                       "and a grid of --set overrides) as a run directory, "
                                       "on an embedded Dask cluster or an existing one; "
                                       "then write results.csv, summary.md and plots/.")
    sweep.add_argument("sweep", type=Path, help="sweep TOML file")
    sweep.add_argument("--out", help="sweep directory (default: the file's `out`, else "
                                     "runs/sweeps/<name>)")
    sweep.add_argument("--seeds", type=int, nargs="+", help="replace the file's seeds")
    sweep.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="use this Dask scheduler instead of an embedded local cluster")
    sweep.add_argument("--workers", type=int, help="worker processes of the embedded cluster "
                                                   "(default: one per core)")
    sweep.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    sweep.set_defaults(func=_cmd_sweep)

    check_run = sub.add_parser("check-run", help="say what became of a run directory",
                               description="Report a run directory's status (a run left "
                                           "'running' by a process that is gone: killed), "
                                           "its log rows against its ticks, its metrics "
                                           "and learned state. Exit 1 unless completed.")
    check_run.add_argument("run", type=Path, help="run directory")
    check_run.set_defaults(func=_cmd_check_run)
    list_runs = sub.add_parser("list-runs", help="list the run directories under a directory",
                               description="List every run directory under ROOT with its "
                                           "status (killed runs told apart), rows and "
                                           "scenario.")
    list_runs.add_argument("root", type=Path, nargs="?", default=Path("runs"),
                           help="where to look (default runs/)")
    list_runs.set_defaults(func=_cmd_list_runs)

    export = sub.add_parser("export-mcap", help="write run.mcap of a finished run directory",
                            description="Turn a run directory's log (every declared "
                                        "signal), CAN trace and metrics into an MCAP file "
                                        "for Foxglove (frames are not in a run directory: "
                                        "record them with `handeye run --mcap`).")
    export.add_argument("run", type=Path, help="run directory")
    export.add_argument("--out", type=Path, help="MCAP file (default RUN/run.mcap)")
    export.set_defaults(func=_cmd_export_mcap)

    lst = sub.add_parser("list", help="list registered plug-ins by kind",
                         description="List every registered plug-in with its distribution.")
    lst.set_defaults(func=_cmd_list)

    check = sub.add_parser("check", help="run the conformance checker on a plug-in",
                           description="Build a registered plug-in with its default "
                                       "parameters and check it against its interface.")
    check.add_argument("name", help="plug-in name (see `handeye list`) or module:Class")
    check.add_argument("--kind", choices=list(GROUPS), help="plug-in kind, if ambiguous")
    check.set_defaults(func=_cmd_check)

    from handeye_hal.remote.commands import register as register_rig
    register_rig(sub)

    for ep in importlib.metadata.entry_points(group=COMMANDS_GROUP):
        try:
            ep.load()(sub)
        except Exception as exc:  # a broken extension must not break the core commands
            log.warning("command extension %s failed to load: %s", ep.name, exc)
    return parser


def _quiet_console(record: logging.LogRecord) -> bool:
    """Without --verbose the console shows our own warnings only: a failure is reported
    once, by the one-line error, and third-party libraries' messages go to run.log."""
    return record.name.startswith("handeye") and not getattr(record, "reported", False)


def _crash_report(exc: BaseException, run_directory: Path | None) -> Path:
    """Write the traceback and versions into the run directory, or a temporary file."""
    import platform
    import tempfile
    import traceback

    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    text = (f"handeye-hal {__version__}, Python {platform.python_version()} on "
            f"{platform.platform()}\ncommand: {' '.join(sys.argv)}\n\n"
            + "".join(traceback.format_exception(exc)))
    for directory in ([Path(run_directory)] if run_directory else []) + [
            Path(tempfile.gettempdir())]:
        path = directory / f"handeye-crash-{stamp}-{os.getpid()}.txt"
        try:
            path.write_text(text, encoding="utf-8")
            return path
        except OSError:
            continue
    return Path("(the crash report could not be written)")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    console = logging.StreamHandler(sys.stderr)
    console.setLevel(logging.INFO if args.verbose else logging.WARNING)
    console.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    if not args.verbose:
        console.addFilter(_quiet_console)
    # The root logger passes INFO on so that each run's run.log gets it; the console
    # shows it only with --verbose.
    logging.basicConfig(level=logging.INFO, handlers=[console])
    try:
        return int(args.func(args))
    except HandeyeError as exc:
        if args.debug:
            raise
        message = str(exc).replace("\n", " ")
        print(f"handeye: error: {message}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader of our output went away (`handeye run ... | head`): not an error of
        # ours; point stdout at /dev/null so the interpreter's final flush stays quiet
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:  # the file system or the OS refused (a full disk, permissions)
        if args.debug:
            raise
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"handeye: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("handeye: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: one line here, the whole story in a crash report
        if args.debug:
            raise
        report = _crash_report(exc, getattr(args, "run_directory", None))
        print(f"handeye: internal error: {type(exc).__name__}: {str(exc)[:200]}; a crash "
              f"report is in {report} (please attach it to a bug report)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
