"""One tick of the loop, and the signals every run records.

::

    direct    scenario events; task.direct(t)          (the only place the world is scripted)
    sense     robot.read_state(), camera.capture(), valves.read_pressures()
    perceive  perception(frame, attention)             -> Observation.features
    refer     task.reference(t)
    decide    controller.step(observation, reference)
    act       robot.command(), valves.set_pressures(), gripper.set_active()
    judge     task.judge(observation, reference, command, truth)   (observes only)
    record    recorder.append(values of the declared signals)
    advance   plant.step(period) and lock-step drivers; a real-time clock then sleeps

The same loop serves a simulated plant (as fast as possible), a paced real-time run and a
hardware-in-the-loop run whose devices come from drivers.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from handeye_hal.clock import Clock
from handeye_hal.errors import DeviceOperationError
from handeye_hal.events import Event
from handeye_hal.mcap_log import McapLog
from handeye_hal.plant import DeviceSet, Steppable
from handeye_hal.recording import RunRecorder
from handeye_hal.rig import Rig
from handeye_hal.signals import Signal, check_values, qualified
from handeye_hal.types import Attention, Command, CommandMode, Observation, Reference

__all__ = ["act_and_judge", "apply_command", "declared_signals", "direct", "run_ticks", "sense"]

log = logging.getLogger(__name__)

_MODES = ("none", *(m.value for m in CommandMode))


def _joint_unit(units: tuple[str, ...], suffix: str = "") -> str:
    """One unit for a joint vector; entries of different units are listed, comma-separated."""
    if len(set(units)) == 1:
        return units[0] + suffix
    return ",".join(u + suffix for u in units)


def declared_signals(rig: Rig, events: bool) -> tuple[Signal, ...]:
    """Every signal of the run: the runner's own, features, ctrl.*, task.*, truth.*."""
    d = rig.description
    out = [Signal("t", "s", "simulated time of the tick")]
    if d.n_joints:
        robot = rig.devices.robot
        units = robot.joint_units if robot is not None else ("rad",) * d.n_joints
        n, names = (d.n_joints,), d.joint_names
        out += [Signal("q", _joint_unit(units), "measured joint positions", n, names),
                Signal("dq", _joint_unit(units, "/s"), "measured joint velocities", n, names),
                Signal("q_ref", _joint_unit(units), "wanted joint positions (NaN: none)",
                       n, names),
                Signal("u", _joint_unit(units) + " or " + _joint_unit(units, "/s"),
                       "joint command values in the mode u_mode (NaN: none sent)", n, names),
                Signal("u_mode", "1", "mode of the joint command sent", levels=_MODES)]
    if d.n_channels:
        c, names = (d.n_channels,), d.valve_channels
        out += [Signal("p", "Pa", "measured pressures", c, names),
                Signal("p_cmd", "Pa", "pressure set-points (NaN: none sent)", c, names)]
    if d.camera is not None:
        out += [Signal("frame.sequence", "1", "camera frame counter"),
                Signal("frame.t", "s", "exposure time of the newest frame")]
    if d.has_gripper:
        out.append(Signal("gripper", "1", "gripper command: 1 grip, 0 release, NaN none"))
    if events:
        out.append(Signal("events", "1", "number of scenario events applied so far"))
    out += rig.perception.qualified_signals()
    out += qualified("ctrl", rig.controller.signals())
    out += qualified("task", rig.task.signals())
    if rig.plant is not None:
        out += qualified("truth", rig.plant.signals())
    return tuple(out)


def run_ticks(rig: Rig, recorder: RunRecorder, steppables: list[Steppable], clock: Clock,
              period: float, n_ticks: int, events: tuple[Event, ...],
              tick_times: list[float] | None = None,
              mcap: McapLog | None = None) -> Iterator[int]:
    """Run the ticks, yielding each tick's index once it is recorded.

    ``tick_times`` receives each tick's wall time from its start to the clock's wait [s]
    (what a real-time run must fit into its period); ``mcap`` records each tick too.
    """
    controller_name = f"controller {type(rig.controller).__name__}"
    task_name = f"task {type(rig.task).__name__}"
    plant_name = f"plant {type(rig.plant).__name__}"
    # declarations are fixed for the run: read them once
    published = (("ctrl", controller_name, rig.controller.signals(), rig.controller.diagnostics),
                 ("task", task_name, rig.task.signals(), rig.task.diagnostics),
                 ("truth", plant_name, rig.plant.signals() if rig.plant else (),
                  rig.plant.truth if rig.plant else dict))
    attention: Mapping[str, Attention] = {}
    applied = 0
    for tick in range(n_ticks):
        started = time.perf_counter()
        t = tick * period
        applied = direct(rig, events, applied, t)
        observation, reference = sense(rig, t, attention)
        command = rig.controller.step(observation, reference)
        truth = act_and_judge(rig, observation, reference, command)
        attention = command.attention
        values = _standard(t, observation, reference, command, rig.description.n_joints)
        if rig.description.has_gripper:
            values["gripper"] = np.nan if command.gripper_active is None \
                else float(command.gripper_active)
        if events:
            values["events"] = float(applied)
        for label, found in observation.features.items():
            values.update((f"features.{label}.{k}", v) for k, v in found.items())
        for prefix, owner, signals, source in published:
            given = truth if prefix == "truth" else source()
            checked = check_values(owner, signals, given)
            values.update((f"{prefix}.{k}", v) for k, v in checked.items())
        recorder.append(values)
        if mcap is not None:
            mcap.append(t, values, observation.frame, rig.plant.poses() if rig.plant else None)
        for item in steppables:
            item.step(period)
        if tick_times is not None:
            tick_times.append(time.perf_counter() - started)
        clock.wait()
        yield tick
        if rig.task.finished:
            log.info("task finished at t = %.3f s", t + period)
            return


def direct(rig: Rig, events: tuple[Event, ...], applied: int, t: float) -> int:
    """The *direct* step: the scenario events due by ``t`` [s] (after the first
    ``applied``), then ``task.direct(t)``; returns how many events are applied now."""
    while applied < len(events) and events[applied].at <= t + 1e-9:
        assert rig.plant is not None  # checked when the scenario was read
        for name, value in events[applied].changes.items():
            rig.plant.adjust(name, value)
            log.info("t = %.3f s: %s set to %g", t, name, value)
        applied += 1
    rig.task.direct(t)
    return applied


def sense(rig: Rig, t: float, attention: Mapping[str, Attention]
          ) -> tuple[Observation, Reference]:
    """The *sense*, *perceive* and *refer* steps: what the controller decides on."""
    observation = rig.devices.observe(t)
    features = rig.perception(observation.frame, attention)
    if features:
        observation = dataclasses.replace(observation, features=features)
    return observation, rig.task.reference(t)


def act_and_judge(rig: Rig, observation: Observation, reference: Reference,
                  command: Command) -> dict[str, Any]:
    """The *act* and *judge* steps; returns the plant's truth the task was shown."""
    apply_command(rig.devices, command)
    truth = rig.plant.truth() if rig.plant else {}
    rig.task.judge(observation, reference, command, truth)
    return truth


def _standard(t: float, obs: Observation, ref: Reference, cmd: Command,
              n_joints: int) -> dict[str, Any]:
    values: dict[str, Any] = {"t": t}
    if obs.joints is not None:
        values["q"], values["dq"] = obs.joints.q, obs.joints.dq
        values["q_ref"] = ref.q if ref.q is not None and ref.q.shape == (n_joints,) \
            else np.full(n_joints, np.nan)
        if cmd.joints is not None:
            values["u"], values["u_mode"] = cmd.joints.values, _MODES.index(cmd.joints.mode.value)
        else:
            values["u"], values["u_mode"] = np.full(n_joints, np.nan), 0.0
    if obs.pressures is not None:
        values["p"] = obs.pressures.p
        values["p_cmd"] = cmd.pressures if cmd.pressures is not None \
            else np.full(obs.pressures.p.shape, np.nan)
    if obs.frame is not None:
        values["frame.sequence"], values["frame.t"] = float(obs.frame.sequence), obs.frame.t
    return values


def apply_command(devices: DeviceSet, command: Command) -> None:
    """Send a command to the devices it addresses."""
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
