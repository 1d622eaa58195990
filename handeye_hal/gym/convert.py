"""Observations and actions as flat arrays: what a Gymnasium agent and a policy see.

Numpy only (no Gymnasium), so the ``policy`` controller can use it on any rig.

Observation: a dict of float32 arrays, one per declared quantity the controller may see
(never the truth): ``q``, ``dq`` (joints), ``p`` (pressures),
``features/<label>/<name>`` (the perception stage's), ``reference/q``, ``reference/dq``
and ``reference/<field>`` for every other field the task declares (what it wants), and
optionally ``frame`` (uint8). Keys hold no ``.`` (PyTorch refuses it in module names, so
Stable-Baselines3's ``MultiInputPolicy`` would), and a scalar is an array of shape (1,)
(agents and their checkers want arrays, never numpy scalars). NaN (a lost feature, an
encoder without velocities) becomes 0: agents need finite inputs; the features' own flags
(``visible``, ``target_visible``) say what was seen.

Action: one float array, the concatenation of the rig's commanded quantities: valve
pressures [Pa] within the valves' range, then joint set-points within the limits (in the
``joint_mode``: position [rad] or velocity [rad/s]), then the gripper (> 0.5 grips).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.references import JOINT_SLOTS
from handeye_hal.signals import Signal
from handeye_hal.types import (
    Command,
    CommandMode,
    JointCommand,
    Observation,
    Reference,
    RigDescription,
)

__all__ = ["ActionLayout", "ObservationLayout"]


@dataclass(frozen=True)
class ObservationLayout:
    """The observation dict's keys and shapes, and whether it holds the frame."""

    shapes: Mapping[str, tuple[int, ...]]
    frame_shape: tuple[int, ...] | None

    @classmethod
    def of(cls, rig: RigDescription, fields: Sequence[Signal], frames: bool
           ) -> ObservationLayout:
        """The layout of ``rig``, with the task's declared reference ``fields``
        (:meth:`~handeye_hal.task.Task.reference_fields`: ``q`` and ``dq`` of the joint
        slots, every named field) and the camera frame if ``frames``."""
        shapes: dict[str, tuple[int, ...]] = {}
        if rig.n_joints:
            shapes["q"] = shapes["dq"] = (rig.n_joints,)
        if rig.n_channels:
            shapes["p"] = (rig.n_channels,)
        for label, signals in rig.features.items():
            for signal in signals:
                shapes[f"features/{label}/{signal.name}"] = tuple(signal.shape) or (1,)
        for signal in fields:
            if signal.name != "ddq":  # (the acceleration is left out, as it always was)
                shapes[f"reference/{signal.name}"] = tuple(signal.shape) or (1,)
        frame = None
        if frames and rig.camera is not None:
            frame = rig.camera.image_shape
        return cls(shapes=shapes, frame_shape=frame)

    def observe(self, observation: Observation, reference: Reference) -> dict[str, np.ndarray]:
        """The observation dict of one tick."""
        out: dict[str, np.ndarray] = {}
        for key, shape in self.shapes.items():
            value = self._value(key, observation, reference)
            array = np.asarray(value, dtype=np.float32).reshape(shape)
            out[key] = np.nan_to_num(array, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        if self.frame_shape is not None:
            frame = observation.frame
            out["frame"] = frame.image if frame is not None else \
                np.zeros(self.frame_shape, np.uint8)
        return out

    @staticmethod
    def _value(key: str, observation: Observation, reference: Reference) -> object:
        joints, pressures = observation.joints, observation.pressures
        if key in ("q", "dq"):
            return getattr(joints, key) if joints is not None else np.nan
        if key == "p":
            return pressures.p if pressures is not None else np.nan
        if key.startswith("features/"):
            _, label, name = key.split("/", 2)
            return observation.features.get(label, {}).get(name, np.nan)
        name = key.split("/", 1)[1]
        field = getattr(reference, name) if name in JOINT_SLOTS else reference.fields.get(name)
        return field if field is not None else np.nan


@dataclass(frozen=True)
class ActionLayout:
    """The action vector's parts: (pressures, joints, gripper) sizes and its bounds."""

    pressures: int
    joints: int
    gripper: bool
    mode: CommandMode | None
    low: FloatArray
    high: FloatArray

    @classmethod
    def of(cls, rig: RigDescription, joint_mode: str = "position") -> ActionLayout:
        """The action layout of ``rig``: everything it can be commanded with."""
        low, high = [], []
        pressures = rig.n_channels
        if pressures:
            low += [rig.pressure_range[0]] * pressures
            high += [rig.pressure_range[1]] * pressures
        mode = None
        joints = 0
        if rig.command_modes and rig.joint_limits is not None:
            mode = CommandMode(joint_mode)
            if mode not in rig.command_modes:
                have = ", ".join(sorted(m.value for m in rig.command_modes))
                raise ConfigError(f"the robot takes {have} commands, not {joint_mode}",
                                  path="joint_mode")
            joints = rig.n_joints
            limits = rig.joint_limits
            if mode is CommandMode.POSITION:
                low += list(limits.lower)
                high += list(limits.upper)
            else:
                bound = limits.bound(mode)
                low += list(-bound)
                high += list(bound)
        if rig.has_gripper:
            low.append(0.0)
            high.append(1.0)
        if not low:
            raise ConfigError("the rig has nothing to command (no valves, no commandable "
                              "joints, no gripper)")
        return cls(pressures=pressures, joints=joints, gripper=rig.has_gripper, mode=mode,
                   low=np.array(low, dtype=float), high=np.array(high, dtype=float))

    @property
    def size(self) -> int:
        return len(self.low)

    def command(self, action: FloatArray) -> Command:
        """The command of an action vector, clipped into the bounds (a finite action
        outside them is an agent's business; the devices refuse nothing then)."""
        action = np.asarray(action, dtype=float).reshape(-1)
        if action.shape != (self.size,) or not np.all(np.isfinite(action)):
            raise ConfigError(f"expected a finite action of shape ({self.size},), got "
                              f"{action.shape} {action if action.size < 10 else ''}")
        action = np.clip(action, self.low, self.high)
        p, j = self.pressures, self.joints
        pressures = action[:p] if p else None
        joints = JointCommand(self.mode, action[p:p + j]) if j and self.mode else None
        gripper = bool(action[p + j] > 0.5) if self.gripper else None
        return Command(joints=joints, pressures=pressures, gripper_active=gripper)
