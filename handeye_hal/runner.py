"""Run a scenario: build its rig, run its session (:mod:`handeye_hal.session`), write the record.

A run always leaves a complete run directory: the log up to the last recorded tick, the
metrics computed from it, the plots, the learned state of a learning controller and a
manifest saying how the run ended (``completed``, ``interrupted``, ``failed``).
"""

from __future__ import annotations

import contextlib
import logging
import signal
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
from handeye_hal.mcap_log import McapLog, can_messages
from handeye_hal.products import score, write_products
from handeye_hal.recording import RunRecorder
from handeye_hal.registry import Registry
from handeye_hal.rig import Rig, build, plant_seed
from handeye_hal.run_logfile import RunLogFile
from handeye_hal.scenario import Scenario
from handeye_hal.session import Session
from handeye_hal.stopping import Terminated, between_ticks, shielded, stop_signal, terminate_raises

__all__ = ["RunResult", "build", "plant_seed", "run_scenario"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunResult:
    """Outcome of a run.

    Attributes
    ----------
    directory : Path
    status : str
        ``"completed"``, ``"interrupted"`` (Ctrl-C), ``"terminated"`` (SIGTERM, SIGHUP,
        SIGQUIT) or
        ``"failed"``.
    metrics : dict of str to float
    ticks : int
        Ticks recorded in the log.
    sim_time, wall_time : float
        [s]
    overruns : int
        Real-time ticks that missed their deadline (0 for simulated time).
    signal : int or None
        The signal that stopped the run (SIGINT, SIGTERM, SIGHUP, SIGQUIT), else None.
    """

    directory: Path
    status: str
    metrics: dict[str, float]
    ticks: int
    sim_time: float
    wall_time: float
    overruns: int
    signal: int | None = None

    @property
    def exit_code(self) -> int:
        """The shell's convention: 0 completed, 128 + the signal's number when stopped by
        one (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP, 131 SIGQUIT), 2 otherwise."""
        if self.status == "completed":
            return 0
        return 128 + self.signal if self.signal is not None else 2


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
    run_log = RunLogFile(directory / "run.log")  # closed in the `finally` below
    log.info("run %r -> %s (realtime=%s)", scenario.name, directory, realtime)
    clock: Clock = RealTimeClock(scenario.period) if realtime else SimulatedClock(scenario.period)
    status, error, stopped_by = "failed", None, None
    rig: Rig | None = None
    session: Session | None = None
    mcap: McapLog | None = None
    with terminate_raises():
        try:
            rig = build(scenario, registry=registry, run_directory=directory)
            run_log.attach(_plugin_packages(rig))
            if learned is not None:
                load_learned(rig.controller, Path(learned))
                # config.toml alone no longer reproduces the run: say where it started from
                recorder.update_manifest(learned_from=str(Path(learned).resolve()))
            session = Session(rig, scenario.period, events=scenario.events, sinks=[recorder],
                              clock=clock)
            recorder.start(session.signals)
            if scenario.recording.mcap:
                mcap = McapLog(directory / "run.mcap", session.signals,
                               (directory / "config.toml").read_text(),
                               poses=rig.plant.poses if rig.plant else None,
                               live=scenario.recording.live)
                session.sinks.append(mcap)
                if mcap.live_url:
                    log.warning("live view on %s (Foxglove: Open connection, Foxglove "
                                "WebSocket)", mcap.live_url)
                    recorder.update_manifest(live=mcap.live_url)
            with _progress(scenario, progress) as bar, between_ticks() as pending:
                clock.start()
                for _ in range(scenario.n_ticks):
                    session.step()
                    bar.update(1)
                    pending.check()
                    if session.finished:
                        log.info("task finished at t = %.3f s", session.t)
                        break
            status = "completed"
        except (KeyboardInterrupt, Terminated) as exc:
            status, stopped_by = _stopped(exc, recorder.rows), _signal_of(exc)
        except Exception as exc:
            stop = stop_signal(exc)
            if stop is None:
                error = f"{type(exc).__name__}: {exc}"
                # run.log keeps it; the CLI reports it once, as its one-line error
                log.error("run failed after %d ticks: %s", recorder.rows, error,
                          extra={"reported": True})
                raise
            # it landed inside C++ code, before the loop
            status, stopped_by = _stopped(stop, recorder.rows), _signal_of(stop)
        finally:
            with shielded() as hurry:  # a second Ctrl-C must not lose the record
                if rig is not None:
                    rig.release_hardware()  # before the products: see Rig.release_hardware
                metrics = _finish(recorder, rig, scenario, directory, status, hurry)
                if rig is not None:
                    _report_plant(recorder, rig)
                    rig.close()
                if mcap is not None:
                    lockstep = all(bool(getattr(d, "lockstep", True)) for d in (
                        [*rig.drivers, *(d for s in rig.shadows for d in s.drivers)]
                        if rig is not None else []))
                    finish_mcap(mcap, directory, metrics, status, scenario.period, lockstep)
                ticks = recorder.rows
                try:
                    recorder.close(status, ticks=ticks, sim_time=ticks * scenario.period,
                                   overruns=clock.overruns, realtime=realtime, error=error,
                                   metrics=metrics,
                                   tick_time=_tick_time(session.tick_times if session else []),
                                   **({"stop_signal": signal.Signals(stopped_by).name}
                                      if stopped_by is not None else {}))
                finally:
                    run_log.close()
    return RunResult(directory, status, metrics, ticks, ticks * scenario.period,
                     recorder.wall_time, clock.overruns, stopped_by)


def _report_plant(recorder: RunRecorder, rig: Rig) -> None:
    """What the plant says about the run (a served rig: its link) into the manifest and
    run.log; never raises."""
    if rig.plant is None:
        return
    try:
        report = rig.plant.report()
        if report:
            recorder.update_manifest(plant=report)
            log.info("plant report: %s", report)
    except Exception as exc:
        log.warning("the plant's report could not be taken: %s", exc)


def _plugin_packages(rig: Rig) -> set[str]:
    """The top-level packages of the rig's plug-ins (their loggers go to run.log)."""
    parts = [rig.plant, rig.controller, rig.task, *rig.drivers,
             *rig.perception.perceivers.values()]
    return {type(part).__module__.split(".")[0] for part in parts if part is not None}


def _signal_of(exc: BaseException) -> int:
    return signal.SIGINT if isinstance(exc, KeyboardInterrupt) else \
        getattr(exc, "signum", signal.SIGTERM)


def _stopped(exc: BaseException, rows: int) -> str:
    """The run status for a stop by signal, logged."""
    status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "terminated"
    log.warning("%s after %d ticks; everything recorded so far is kept", status, rows)
    return status


def finish_mcap(mcap: McapLog, directory: Path, metrics: dict[str, float], status: str,
                period: float, lockstep: bool = True) -> None:
    """The CAN trace's frames, the metrics and the status into ``run.mcap``, then its
    summary; never raises (the log matters more)."""
    try:
        try:
            mcap.add_can(can_messages(directory / "can.log"), period, lockstep)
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


def _finish(recorder: RunRecorder, rig: Rig | None, scenario: Scenario, directory: Path,
            status: str, hurry: threading.Event) -> dict[str, float]:
    """Write what the run got to: learned state, metrics, the task's data, plots. Never
    raises; with ``hurry`` set (a second signal) the plots are left out. After a failure,
    what cannot be written goes to run.log only: the console reports the failure itself,
    once."""
    quiet = status == "failed"
    extra = {"reported": True} if quiet else {}
    try:
        recorder.flush()
    except OSError as exc:
        log.error("the log could not be flushed: %s", exc, extra=extra)
    if rig is None:
        return {}
    if isinstance(rig.controller, LearnedState):
        try:
            save_learned(rig.controller, directory / "learned", status)
        except Exception as exc:  # the log and metrics matter more
            log.warning("the learned state could not be saved: %s", exc, extra=extra)
    run_log = recorder.log()
    metrics: dict[str, float] = {}
    if run_log.rows:
        try:
            metrics = score(rig.task, run_log)
        except Exception as exc:  # a short, interrupted log must not hide the run
            log.warning("metrics could not be computed: %s", exc, extra=extra)
            recorder.update_manifest(metrics_error=f"{type(exc).__name__}: {exc}")
    if hurry.is_set():
        log.warning("asked again to stop: the plots are left out")
    write_products(rig.task, run_log, directory, scenario.name, metrics,
                   plots=scenario.recording.plots and not hurry.is_set(), quiet=quiet)
    return metrics


@contextlib.contextmanager
def _progress(scenario: Scenario, enabled: bool) -> Iterator[Any]:
    bar = tqdm(total=scenario.n_ticks, desc=scenario.name, unit="tick", delay=2.0,
               disable=not enabled, file=sys.stderr, leave=False, dynamic_ncols=True)
    try:
        yield bar
    finally:
        bar.close()
