"""The loop runner: builds a rig from a scenario and runs sense-decide-act-record ticks.

One tick (ARCHITECTURE.md)::

    sense    robot.read_state(), camera.capture(), valves.read_pressures()
    refer    task.reference(t)
    decide   controller.step(observation, reference)
    act      robot.command(), valves.set_pressures(), gripper.set_active()
    record   recorder.append(row)             (flushed as it goes)
    advance  plant.step(period) and lock-step drivers; a real-time clock then sleeps

The same loop serves a simulated plant (as fast as possible), a paced real-time run and a
hardware-in-the-loop run whose devices come from drivers.
"""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from handeye_hal.clock import Clock, RealTimeClock, SimulatedClock
from handeye_hal.controller import Controller, LearnedState
from handeye_hal.driver import Driver
from handeye_hal.errors import ConfigError, DeviceOperationError
from handeye_hal.plant import DeviceSet, Plant, Steppable
from handeye_hal.plotting import plot_standard
from handeye_hal.recording import RunRecorder
from handeye_hal.registry import Registry, default_registry
from handeye_hal.scenario import Event, PluginConfig, Scenario
from handeye_hal.task import Task
from handeye_hal.types import Command, Observation, Reference, RigDescription

__all__ = ["RunResult", "build", "plant_seed", "run_scenario"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunResult:
    """Outcome of a run.

    Attributes
    ----------
    directory : Path
    status : str
        ``"completed"``, ``"interrupted"`` or ``"failed"``.
    metrics : dict of str to float
    ticks : int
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


def _construct(config: PluginConfig, section: str, registry: Registry, *args: Any) -> Any:
    factory = registry.load(config.kind, config.name)
    try:
        return factory(*args, **config.params)
    except ConfigError as exc:
        raise exc.at(section) from exc
    except (ValueError, TypeError) as exc:
        raise ConfigError(str(exc), path=section) from exc


@dataclass
class Rig:
    """Everything a run is built from; see :func:`build`."""

    plant: Plant | None
    drivers: list[Driver]
    devices: DeviceSet
    description: RigDescription
    controller: Controller
    task: Task

    def close(self) -> None:
        errors = []
        for closer in (self.controller.close, *(d.close for d in self.drivers),
                       *(dev.close for dev in self.devices.present().values()),
                       *([self.plant.close] if self.plant else [])):
            try:
                closer()
            except Exception as exc:  # close everything even if one part fails
                errors.append(exc)
        if errors:
            log.warning("errors while closing the rig: %s", "; ".join(map(str, errors)))


def plant_seed(seed: int) -> int:
    """The seed :func:`build` gives the plant for a scenario seed (for plants run elsewhere,
    such as behind a CAN bus, that must reproduce an in-process run)."""
    plant_seq = np.random.SeedSequence(seed).spawn(3)[0]
    return int(plant_seq.generate_state(1)[0])


def build(scenario: Scenario, *, registry: Registry | None = None,
          run_directory: Path | None = None) -> Rig:
    """Build and activate plant, drivers, devices, controller and task of a scenario.

    Seeds: one :class:`numpy.random.SeedSequence` from ``scenario.seed`` is split into the
    plant's, the controller's and the task's streams, so a run is reproducible.
    """
    registry = registry or default_registry
    _, controller_seq, task_seq = np.random.SeedSequence(scenario.seed).spawn(3)
    plant: Plant | None = None
    drivers: list[Driver] = []
    devices = DeviceSet()
    opened: list[Any] = []
    try:
        if scenario.plant is not None:
            plant = _construct(scenario.plant, "plant", registry)
            opened.append(plant)
            if not isinstance(plant, Plant):
                raise ConfigError(f"{scenario.plant.name!r} is not a Plant", path="plant.name")
            plant.reset(plant_seed(scenario.seed))
            devices = plant.devices
            for i, event in enumerate(scenario.events):
                for name in event.changes:
                    if name not in plant.adjustable:
                        raise ConfigError(
                            f"{scenario.plant.name!r} cannot adjust {name!r} during a run; it "
                            f"offers {', '.join(sorted(plant.adjustable)) or 'nothing'}",
                            path=f"events[{i}].set.{name}")
        for i, config in enumerate(scenario.drivers):
            driver = _construct(config, f"drivers[{i}]", registry)
            opened.append(driver)
            if run_directory is not None:
                driver.attach_run_directory(run_directory)
            drivers.append(driver)
            devices = devices.overridden_by(driver.devices)
        for device in devices.present().values():
            device.activate()
        description = devices.describe(scenario.period)
        controller = _construct(scenario.controller, "controller", registry, description)
        opened.append(controller)
        controller.reset(np.random.default_rng(controller_seq))
        task = _construct(scenario.task, "task", registry)
        task.reset(description, np.random.default_rng(task_seq), plant)
    except BaseException:
        for device in devices.present().values():
            device.close()
        for item in reversed(opened):
            item.close()
        raise
    return Rig(plant, drivers, devices, description, controller, task)


def run_scenario(
    scenario: Scenario,
    directory: str | Path,
    *,
    realtime: bool | None = None,
    progress: bool = True,
    registry: Registry | None = None,
    learned: Path | None = None,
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
    log.info("run %r -> %s (realtime=%s)", scenario.name, directory, realtime)
    clock: Clock = RealTimeClock(scenario.period) if realtime else SimulatedClock(scenario.period)
    status, error, ticks, sim_time = "failed", None, 0, 0.0
    rig: Rig | None = None
    try:
        rig = build(scenario, registry=registry, run_directory=directory)
        if learned is not None:
            _load_learned(rig.controller, Path(learned))
            # config.toml alone no longer reproduces the run: say where it started from
            recorder.update_manifest(learned_from=str(Path(learned).resolve()))
        _declare_columns(recorder, rig)
        steppables: list[Steppable] = [rig.plant] if rig.plant else []
        steppables += [d for d in rig.drivers if isinstance(d, Steppable)]
        with _progress(scenario, progress) as bar:
            clock.start()
            for tick in _ticks(rig, recorder, steppables, clock, scenario.period,
                               scenario.n_ticks, scenario.events):
                ticks = tick + 1
                sim_time = ticks * scenario.period
                bar.update(1)
        status = "completed"
    except KeyboardInterrupt:
        status = "interrupted"
        log.warning("interrupted after %d ticks; everything recorded so far is kept", ticks)
    except Exception as exc:
        error = f"{type(exc).__name__}: {exc}"
        # run.log keeps it; the CLI reports it once, as its one-line error
        log.error("run failed after %d ticks: %s", ticks, error, extra={"reported": True})
        raise
    finally:
        metrics = _finish(recorder, rig, scenario, directory)
        if rig is not None:
            rig.close()
        recorder.close(status, ticks=ticks, sim_time=sim_time, overruns=clock.overruns,
                       realtime=realtime, error=error, metrics=metrics)
    return RunResult(directory, status, metrics, ticks, sim_time, recorder.wall_time,
                     clock.overruns)


def _ticks(rig: Rig, recorder: RunRecorder, steppables: list[Steppable], clock: Clock,
           period: float, n_ticks: int, events: tuple[Event, ...]) -> Iterator[int]:
    devices = rig.devices
    channels = rig.description.valve_channels
    joints = rig.description.joint_names
    applied = 0
    for tick in range(n_ticks):
        t = tick * period
        while applied < len(events) and events[applied].at <= t + 1e-9:
            assert rig.plant is not None  # checked when the scenario was read
            for name, value in events[applied].changes.items():
                rig.plant.adjust(name, value)
                log.info("t = %.3f s: %s set to %g", t, name, value)
            applied += 1
        observation = devices.observe(t)
        reference = rig.task.reference(t)
        command = rig.controller.step(observation, reference)
        _apply(devices, command)
        truth = rig.plant.truth() if rig.plant else {}
        rig.task.update(observation, reference, command, truth)
        row = _row(t, observation, reference, command, joints, channels,
                   rig.controller.diagnostics(), rig.task.signals(), truth)
        if events:
            row["events"] = float(applied)
        recorder.append(row)
        for item in steppables:
            item.step(period)
        clock.wait()
        yield tick
        if rig.task.finished:
            log.info("task finished at t = %.3f s", t + period)
            return


def _apply(devices: DeviceSet, command: Command) -> None:
    if command.joints is not None:
        if devices.robot is None:
            raise DeviceOperationError("the controller sent a joint command but the rig has "
                                       "no robot")
        devices.robot.command(command.joints)
    if command.pressures is not None:
        if devices.valves is None:
            raise DeviceOperationError("the controller sent pressures but the rig has no valves")
        devices.valves.set_pressures(command.pressures)
    if command.gripper_active is not None:
        if devices.gripper is None:
            raise DeviceOperationError("the controller switched a gripper the rig does not have")
        devices.gripper.set_active(command.gripper_active)


def _row(t: float, obs: Observation, ref: Reference, cmd: Command, joints: tuple[str, ...],
         channels: tuple[str, ...], diagnostics: Mapping[str, float],
         signals: Mapping[str, float], truth: Mapping[str, Any]) -> dict[str, float]:
    row: dict[str, float] = {"t": t}
    if obs.joints is not None:
        row.update(zip((f"q.{j}" for j in joints), obs.joints.q.tolist(), strict=True))
        row.update(zip((f"dq.{j}" for j in joints), obs.joints.dq.tolist(), strict=True))
    if ref.q is not None and len(ref.q) == len(joints):
        row.update(zip((f"q_ref.{j}" for j in joints), ref.q.tolist(), strict=True))
    if cmd.joints is not None:
        row.update(zip((f"u.{j}" for j in joints), cmd.joints.values.tolist(), strict=True))
    if obs.pressures is not None:
        row.update(zip((f"p.{c}" for c in channels), obs.pressures.p.tolist(), strict=True))
    if cmd.pressures is not None:
        row.update(zip((f"p_cmd.{c}" for c in channels), cmd.pressures.tolist(), strict=True))
    if obs.frame is not None:
        row["frame.sequence"] = float(obs.frame.sequence)
    row.update((f"ctrl.{k}", float(v)) for k, v in diagnostics.items())
    row.update((f"task.{k}", float(v)) for k, v in signals.items())
    for key, value in truth.items():
        flat = np.ravel(np.asarray(value, dtype=float))
        if flat.size == 1:
            row[f"truth.{key}"] = float(flat[0])
        else:
            row.update((f"truth.{key}.{i}", float(v)) for i, v in enumerate(flat))
    return row


def _declare_columns(recorder: RunRecorder, rig: Rig) -> None:
    robot = rig.devices.robot
    units = robot.joint_units if robot is not None else ()
    for joint, unit in zip(rig.description.joint_names, units, strict=True):
        recorder.declare(f"q.{joint}", unit, f"measured position of joint {joint}")
        recorder.declare(f"dq.{joint}", f"{unit}/s", f"measured velocity of joint {joint}")
        recorder.declare(f"q_ref.{joint}", unit, f"wanted position of joint {joint}")
        recorder.declare(f"u.{joint}", f"{unit} or {unit}/s", f"joint command of {joint}")
    for channel in rig.description.valve_channels:
        recorder.declare(f"p.{channel}", "Pa", f"measured pressure of {channel}")
        recorder.declare(f"p_cmd.{channel}", "Pa", f"pressure set-point of {channel}")
    recorder.declare("t", "s", "simulated time of the tick")
    recorder.declare("frame.sequence", "1", "camera frame counter")
    recorder.declare("events", "1", "number of scenario events applied so far")


def _load_learned(controller: Controller, directory: Path) -> None:
    if not isinstance(controller, LearnedState):
        raise ConfigError(f"controller {type(controller).__name__} keeps no learned state, so "
                          f"{str(directory)!r} cannot be loaded; leave out --learned")
    if not (directory / "state.json").is_file():
        raise ConfigError(f"no learned state in {str(directory)!r} (expected state.json and "
                          "state.npz, as in the learned/ directory of a run)")
    controller.load_learned(directory)
    log.info("controller starts from the learned state in %s", directory)


def _finish(recorder: RunRecorder, rig: Rig | None, scenario: Scenario,
            directory: Path) -> dict[str, float]:
    recorder.flush()
    if rig is None:
        return {}
    if isinstance(rig.controller, LearnedState):
        try:
            rig.controller.save_learned(directory / "learned")
        except Exception as exc:  # the log and metrics matter more
            log.warning("the learned state could not be saved: %s", exc)
    log_columns = recorder.log()
    metrics: dict[str, float] = {}
    if log_columns.get("t", np.zeros(0)).size:
        try:
            metrics = {k: float(v) for k, v in rig.task.metrics(log_columns).items()}
        except Exception as exc:  # a short, interrupted log must not hide the run
            log.warning("metrics could not be computed: %s", exc)
    recorder.write_metrics(metrics)
    if scenario.recording.plots and log_columns.get("t", np.zeros(0)).size > 1:
        plots = directory / "plots"
        try:
            plot_standard(log_columns, plots, scenario.name)
            rig.task.plot(log_columns, plots)
        except Exception as exc:
            log.warning("plotting failed: %s", exc)
    return metrics


@contextlib.contextmanager
def _progress(scenario: Scenario, enabled: bool) -> Iterator[Any]:
    bar = tqdm(total=scenario.n_ticks, desc=scenario.name, unit="tick", delay=2.0,
               disable=not enabled, file=sys.stderr, leave=False, dynamic_ncols=True)
    try:
        yield bar
    finally:
        bar.close()

