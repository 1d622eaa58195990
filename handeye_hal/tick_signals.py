"""The signals every run records besides the plug-ins' own: their declarations and values.

``t``, ``q``, ``dq``, ``q_ref``, ``u``, ``u_mode``, ``p``, ``p_cmd``, ``frame.*``, ``gripper``
and ``events``, then the perception stage's features, the task's named reference fields
(``ref.*``), the ``ctrl.*``, ``task.*`` and ``truth.*`` families and the shadows'
divergence (``shadow.*``) (:func:`declared_signals`); :func:`standard_values` gives the
runner's own of one tick.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from handeye_hal.references import named_fields
from handeye_hal.rig import Rig
from handeye_hal.shadows import shadow_signals
from handeye_hal.signals import Signal, qualified
from handeye_hal.types import Command, CommandMode, Observation, Reference, RigDescription

__all__ = ["declared_signals", "standard_values"]

_MODES = ("none", *(m.value for m in CommandMode))


def _joint_unit(units: tuple[str, ...], suffix: str = "") -> str:
    """One unit for a joint vector; entries of different units are listed, comma-separated."""
    if len(set(units)) == 1:
        return units[0] + suffix
    return ",".join(u + suffix for u in units)


_MODE_SUFFIX = {CommandMode.POSITION: "", CommandMode.VELOCITY: "/s",
                CommandMode.ACCELERATION: "/s^2"}


def _command_unit(units: tuple[str, ...], modes: frozenset[CommandMode]) -> str:
    """The unit of ``u``: the one of the robot's command mode, or with several modes each
    of them, in the order of ``u_mode``'s levels (``rad|rad/s``: read u_mode to know)."""
    ordered = [m for m in CommandMode if m in modes] or [CommandMode.POSITION]
    return "|".join(_joint_unit(units, _MODE_SUFFIX[m]) for m in ordered)


def declared_signals(rig: Rig, events: bool) -> tuple[Signal, ...]:
    """Every signal of the run: the runner's own, features, ref.*, ctrl.*, task.*, truth.*."""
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
                Signal("u", _command_unit(units, d.command_modes),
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
    out += qualified("ref", named_fields(rig.task.reference_fields()))
    out += qualified("ctrl", rig.controller.signals())
    out += qualified("task", rig.task.signals())
    if rig.plant is not None:
        out += qualified("truth", rig.plant.signals())
    if rig.shadows:
        poses = tuple(rig.plant.poses()) if rig.plant is not None else ()
        out += shadow_signals(rig.shadows, rig.devices, rig.perception.qualified_signals(),
                              poses)
    return tuple(out)


def standard_values(t: float, obs: Observation, ref: Reference, cmd: Command,
                    rig: RigDescription) -> dict[str, Any]:
    """The runner's own signals of one tick (NaN where nothing was wanted or sent)."""
    n_joints = rig.n_joints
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
    if rig.has_gripper:
        values["gripper"] = np.nan if cmd.gripper_active is None \
            else float(cmd.gripper_active)
    return values
