"""The arm plant's devices: its controlled joints and one of its cameras."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from handeye_hal.devices import Camera, Robot
from handeye_hal.types import (
    CameraIntrinsics,
    CommandMode,
    Frame,
    JointCommand,
    JointLimits,
    JointState,
)
from handeye_plants.oscar import camera as lens

if TYPE_CHECKING:
    from handeye_plants.arm.plant import ArmPlant

__all__ = ["FRAME_PERIOD", "ArmCamera", "ArmRobot"]

FRAME_PERIOD = 0.04
"""A frame every 40 ms, as OSCAR's camera."""


class ArmRobot(Robot):
    """The controlled joints, with interruptible set-points or accelerations."""

    def __init__(self, plant: ArmPlant) -> None:
        super().__init__("arm.robot")
        self._plant = plant
        n = len(plant.controlled)
        self._limits = JointLimits(plant.lower, plant.upper, np.full(n, plant.max_velocity),
                                   np.full(n, plant.max_acceleration))

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._plant.controlled

    @property
    def joint_limits(self) -> JointLimits:
        return self._limits

    @property
    def command_modes(self) -> frozenset[CommandMode]:
        return frozenset({CommandMode.POSITION, CommandMode.ACCELERATION})

    def _read_state(self) -> JointState:
        p = self._plant
        return JointState(t=p.time, q=p.trajectory.q.copy(), dq=p.trajectory.dq.copy())

    def _command(self, command: JointCommand) -> None:
        if command.mode is CommandMode.ACCELERATION:
            self._plant.trajectory.set_acceleration(command.values)
        else:
            self._plant.set_target(command.values)


class ArmCamera(Camera):
    """One of the arm plant's cameras (the hand's or a fixed one), OSCAR's lens."""

    def __init__(self, plant: ArmPlant, which: str) -> None:
        super().__init__(f"arm.{which}")
        self._plant, self._which = plant, which
        self._intrinsics = lens.intrinsics(FRAME_PERIOD)

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def _capture(self) -> Frame:
        return self._plant.frame(self._which)
