"""The SoftArm's devices: joint encoders (a read-only Robot) and the servo-valve units."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.devices import PressureValve, Robot
from handeye_hal.types import JointLimits, JointState, PressureState, ValveState, ValveStatus
from handeye_plants.valve_grid import quantise

if TYPE_CHECKING:
    from handeye_plants.softarm.plant import SoftArmPlant

__all__ = ["SoftArmEncoders", "SoftArmValves"]


class SoftArmEncoders(Robot):
    """Optical shaft encoders of the active joints: quantised, noisy angles; no velocities.

    The arm is driven through its valves, so this robot accepts no joint commands. Joint
    velocities are NaN: as on the real arm, controllers estimate them from the angles.
    """

    def __init__(self, plant: SoftArmPlant) -> None:
        super().__init__("softarm.encoders")
        self._plant = plant
        n = plant.n_joints
        self._limits = JointLimits(-plant.half_range, plant.half_range, np.full(n, np.inf))
        self._nan = np.full(n, np.nan)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._plant.joint_names

    @property
    def joint_limits(self) -> JointLimits:
        return self._limits

    def _read_state(self) -> JointState:
        return JointState(t=self._plant.time, q=self._plant.measured_angles(), dq=self._nan)


class SoftArmValves(PressureValve):
    """The servo-drive/servo-valve units: two tubes per joint, 11-bit set-points.

    Channels are ``<joint>.agonist`` (its contraction turns the joint positive) and
    ``<joint>.antagonist``. Set-points are rounded to the 11-bit grid over
    [0, supply]; the measured pressure is the tube pressure, on the same grid.
    """

    def __init__(self, plant: SoftArmPlant) -> None:
        super().__init__("softarm.valves")
        self._plant = plant
        self._channels = tuple(f"{name}.{side}" for name in plant.joint_names
                               for side in ("agonist", "antagonist"))

    @property
    def channel_names(self) -> tuple[str, ...]:
        return self._channels

    @property
    def pressure_range(self) -> tuple[float, float]:
        return (0.0, self._plant.supply_pressure)

    @property
    def resolution_bits(self) -> int:
        return self._plant.valve_bits

    def _write_pressures(self, pressures: FloatArray) -> None:
        self._plant.command_pressures(pressures)

    def _read_pressures(self) -> PressureState:
        plant = self._plant
        p = quantise(plant.tube_pressures, plant.supply_pressure, plant.valve_bits)
        return PressureState(t=plant.time, p=p)

    def _status(self) -> ValveStatus:
        return ValveStatus(state=ValveState.ACTIVE, clamped=(False,) * len(self._channels))
