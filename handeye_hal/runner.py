"""Run a scenario: build its rig, run the loop (:mod:`handeye_hal.loop`), write the record.

A run always leaves a complete run directory: the log up to the last recorded tick, the
metrics computed from it, the plots, the learned state of a learning controller and a
manifest saying how the run ended (``completed``, ``interrupted``, ``failed``).
"""

from __future__ import annotations

import contextlib
import logging
import sys
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from handeye_hal.clock import Clock, RealTimeClock, SimulatedClock
from handeye_hal.controller import LearnedState
from handeye_hal.learned import load_learned, save_learned
from handeye_hal.loop import declared_signals, run_ticks
from handeye_hal.mcap_log import McapLog, can_messages
from handeye_hal.plant import Steppable
from handeye_hal.plotting import plot_standard
from handeye_hal.recording import RunRecorder
from handeye_hal.registry import Registry
from handeye_hal.rig import Rig, build, plant_seed
from handeye_hal.runlog import RunLog
from handeye_hal.scenario import Scenario
from handeye_hal.signals import qualified
from handeye_hal.stopping import Terminated, between_ticks, shielded, stop_signal, terminate_raises
from handeye_hal.task import STANDARD_SIGNALS, Task

__all__ = ["RunResult", "build", "plant_seed", "run_scenario", "score"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunResult:
    """Outcome of a run.

    Attributes
    ----------
    directory : Path
    status : str
        ``"completed"``, ``"interrupted"`` (Ctrl-C), ``"terminated"`` (SIGTERM) or
        ``"failed"``.
    metrics : dict of str to float
    ticks : int
        Ticks recorded in the log.
    sim_time, wall_time : float
        [s]
    overruns : int
        Real-time ticks that missed their deadline (0 for simulated time).
    """

    directory: Path
    status: str
    metrics: dict[str, float]
    ticks: int
    sim_time: float
    wall_time: float
    overruns: int


def run_scenario(
    scenario: Scenario,
    directory: str | Path,
    *,
    realtime: bool | None = None,
    progress: bool = True,
    registry: Registry | None = None,
    learned: Path | None = None,
    manifest_extra: Mapping[str, Any] | None = None,
) -> RunResult:
    """Run ``scenario`` and write its run directory.

    Parameters
    ----------
    scenario : Scenario
    directory : path
        The run directory (created; must not already hold a run).
    realtime : bool, optional
        Overrides ``scenario.realtime``.
    progress : bool
        Show a progress bar on standard error for runs longer than two seconds.
    learned : path, optional
        Start the controller from this learned state (the ``learned/`` directory of an
        earlier run). A controller with a learned state (:class:`LearnedState`) saves it
        into ``<directory>/learned/`` at the end of every run, also a failed one.
    manifest_extra : mapping, optional
        More fields for ``manifest.json`` (a sweep stamps its point's configuration hash).

    Returns
    -------
    RunResult
        Also after Ctrl-C (status ``"interrupted"``); every recorded tick is kept.

    Raises
    ------
    HandeyeError
        Bad configuration, device failure or a diverging simulation; the run directory
        still holds everything recorded, the manifest's ``error`` and ``run.log``.
    """
    directory = Path(directory)
    realtime = scenario.realtime if realtime is None else realtime
    recorder = RunRecorder(directory, scenario.to_dict(), seed=scenario.seed,
                           flush_interval=scenario.recording.flush_interval)
    if manifest_extra:
        recorder.update_manifest(**manifest_extra)
    log.info("run %r -> %s (realtime=%s)", scenario.name, directory, realtime)
    clock: Clock = RealTimeClock(scenario.period) if realtime else SimulatedClock(scenario.period)
    status, error = "failed", None
    rig: Rig | None = None
    tick_times: list[float] = []
    mcap: McapLog | None = None
    with terminate_raises():
        try:
            rig = build(scenario, registry=registry, run_directory=directory)
            if learned is not None:
                load_learned(rig.controller, Path(learned))
                # config.toml alone no longer reproduces the run: say where it started from
                recorder.update_manifest(learned_from=str(Path(learned).resolve()))
            signals = declared_signals(rig, bool(scenario.events))
            recorder.start(signals)
            if scenario.recording.mcap:
                mcap = McapLog(directory / "run.mcap", signals,
                               (directory / "config.toml").read_text())
            steppables: list[Steppable] = [rig.plant] if rig.plant else []
            steppables += [d for d in rig.drivers if isinstance(d, Steppable)]
            with _progress(scenario, progress) as bar, between_ticks() as pending:
                clock.start()
                for _ in run_ticks(rig, recorder, steppables, clock, scenario.period,
                                   scenario.n_ticks, scenario.events, tick_times, mcap):
                    bar.update(1)
                    pending.check()
            status = "completed"
        except (KeyboardInterrupt, Terminated) as exc:
            status = _stopped(exc, recorder.rows)
        except Exception as exc:
            stop = stop_signal(exc)
            if stop is None:
                error = f"{type(exc).__name__}: {exc}"
                # run.log keeps it; the CLI reports it once, as its one-line error
                log.error("run failed after %d ticks: %s", recorder.rows, error,
                          extra={"reported": True})
                raise
            status = _stopped(stop, recorder.rows)  # it landed inside C++ code, before the loop
        finally:
            with shielded() as hurry:  # a second Ctrl-C must not lose the record
                metrics = _finish(recorder, rig, scenario, directory, status, hurry)
                if rig is not None:
                    rig.close()
                if mcap is not None:
                    finish_mcap(mcap, directory, metrics, status)
                ticks = recorder.rows
                recorder.close(status, ticks=ticks, sim_time=ticks * scenario.period,
                               overruns=clock.overruns, realtime=realtime, error=error,
                               metrics=metrics, tick_time=_tick_time(tick_times))
    return RunResult(directory, status, metrics, ticks, ticks * scenario.period,
                     recorder.wall_time, clock.overruns)


def _stopped(exc: BaseException, rows: int) -> str:
    """The run status for a stop by signal, logged."""
    status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "terminated"
    log.warning("%s after %d ticks; everything recorded so far is kept", status, rows)
    return status


def finish_mcap(mcap: McapLog, directory: Path, metrics: dict[str, float], status: str
                ) -> None:
    """The CAN trace's frames, the metrics and the status into ``run.mcap``, then its
    summary; never raises (the log matters more)."""
    try:
        try:
            frames, start = can_messages(directory / "can.log")
            mcap.add_can(frames, start)
        finally:  # the file gets its metrics and summary even without the CAN trace
            mcap.finish({"metrics": metrics, "manifest": {"status": status}})
    except Exception as exc:
        log.warning("run.mcap could not be finished: %s", exc)


def _tick_time(times: list[float]) -> dict[str, float]:
    """Median, 99th percentile and largest wall time of a tick's work [s]."""
    if not times:
        return {}
    values = np.array(times)
    return {"median": float(np.median(values)), "p99": float(np.percentile(values, 99)),
            "max": float(values.max())}


def score(task: Task, log_: RunLog) -> dict[str, float]:
    """The task's metrics of a log, reading only the signals the task may read."""
    own = {s.name for s in qualified("task", task.signals())}
    view = log_.visible_to(f"task {type(task).__name__}", STANDARD_SIGNALS | task.reads | own)
    return {k: float(v) for k, v in task.metrics(view).items()}


def _finish(recorder: RunRecorder, rig: Rig | None, scenario: Scenario, directory: Path,
            status: str, hurry: threading.Event) -> dict[str, float]:
    """Write what the run got to: learned state, metrics, plots. Never raises; with
    ``hurry`` set (a second signal) the plots are left out. After a failure, what cannot
    be written goes to run.log only: the console reports the failure itself, once."""
    quiet = {"reported": True} if status == "failed" else {}
    try:
        recorder.flush()
    except OSError as exc:
        log.error("the log could not be flushed: %s", exc, extra=quiet)
    if rig is None:
        return {}
    if isinstance(rig.controller, LearnedState):
        try:
            save_learned(rig.controller, directory / "learned", status)
        except Exception as exc:  # the log and metrics matter more
            log.warning("the learned state could not be saved: %s", exc, extra=quiet)
    run_log = recorder.log()
    metrics: dict[str, float] = {}
    if run_log.rows:
        try:
            metrics = score(rig.task, run_log)
        except Exception as exc:  # a short, interrupted log must not hide the run
            log.warning("metrics could not be computed: %s", exc, extra=quiet)
            recorder.update_manifest(metrics_error=f"{type(exc).__name__}: {exc}")
    try:
        recorder.write_metrics(metrics)
    except OSError as exc:
        log.error("metrics.json could not be written: %s", exc, extra=quiet)
    if run_log.rows:
        export(rig.task, run_log, directory, quiet)
    if hurry.is_set():
        log.warning("asked again to stop: the plots are left out")
    elif scenario.recording.plots and run_log.rows > 1:
        plots = directory / "plots"
        try:
            plot_standard(run_log, plots, scenario.name)
            rig.task.plot(run_log, plots)
        except Exception as exc:
            log.warning("plotting failed: %s", exc, extra=quiet)
    return metrics


def export(task: Task, run_log: RunLog, directory: Path, quiet: dict[str, bool] | None = None
           ) -> list[Path]:
    """Write the task's data products into ``<directory>/data``; never raises."""
    own = {s.name for s in qualified("task", task.signals())}
    view = run_log.visible_to(f"task {type(task).__name__}",
                              STANDARD_SIGNALS | task.reads | own)
    try:
        return task.export(view, directory / "data")
    except Exception as exc:
        log.warning("the task's data could not be exported: %s", exc, extra=quiet or {})
        return []


@contextlib.contextmanager
def _progress(scenario: Scenario, enabled: bool) -> Iterator[Any]:
    bar = tqdm(total=scenario.n_ticks, desc=scenario.name, unit="tick", delay=2.0,
               disable=not enabled, file=sys.stderr, leave=False, dynamic_ncols=True)
    try:
        yield bar
    finally:
        bar.close()
