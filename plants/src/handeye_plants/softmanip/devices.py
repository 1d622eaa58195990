"""The soft manipulator's devices: three pressure-regulated chambers and the tip camera.

The robot has no joints and no encoders: a controller sees it through the chambers'
pressures and the camera alone, which is the point of seed 003.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.devices import Camera, PressureValve
from handeye_hal.types import CameraIntrinsics, Frame, PressureState, ValveState, ValveStatus
from handeye_plants.softmanip.camera import SIZE, intrinsics_matrix
from handeye_plants.valve_grid import quantise

if TYPE_CHECKING:
    from handeye_plants.softmanip.plant import SoftManipulatorPlant

__all__ = ["ChamberValves", "TipCameraDevice"]

FRAME_PERIOD = 0.05
"""20 Hz (seed 003, section II-B)."""


class ChamberValves(PressureValve):
    """Pressure regulators of chambers 1-3 (at 0°, 120°, 240° about the axis, from x)."""

    def __init__(self, plant: SoftManipulatorPlant) -> None:
        super().__init__("soft-manipulator.chambers")
        self._plant = plant

    @property
    def channel_names(self) -> tuple[str, ...]:
        return ("chamber1", "chamber2", "chamber3")

    @property
    def pressure_range(self) -> tuple[float, float]:
        return (0.0, self._plant.max_pressure)

    @property
    def resolution_bits(self) -> int:
        return self._plant.valve_bits

    def _write_pressures(self, pressures: FloatArray) -> None:
        plant = self._plant
        plant.command_pressures(quantise(pressures, plant.max_pressure, plant.valve_bits))

    def _read_pressures(self) -> PressureState:
        plant = self._plant
        return PressureState(t=plant.time, p=quantise(plant.chamber_pressures,
                                                      plant.max_pressure, plant.valve_bits))

    def _status(self) -> ValveStatus:
        return ValveStatus(state=ValveState.ACTIVE, clamped=(False,) * 3)


class TipCameraDevice(Camera):
    """The endoscopic camera at the tip (:mod:`~handeye_plants.softmanip.camera`)."""

    def __init__(self, plant: SoftManipulatorPlant) -> None:
        super().__init__("soft-manipulator.camera")
        self._plant = plant
        self._intrinsics = CameraIntrinsics(width=SIZE, height=SIZE, K=intrinsics_matrix(),
                                            distortion=np.zeros(2), frame_period=FRAME_PERIOD,
                                            channels=3)

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def _capture(self) -> Frame:
        return self._plant.frame()
