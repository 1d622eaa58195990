"""The :class:`Driver` interface: devices reached through a link instead of a local plant."""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path

from handeye_hal.plant import DeviceSet

__all__ = ["Driver"]


class Driver(ABC):
    """Provides devices (e.g. a PressureValve over CAN) that replace a plant's, by role.

    A driver that links to a lock-step simulation also implements
    :class:`~handeye_hal.plant.Steppable`, and the simulated clock advances it each tick.
    """

    @property
    @abstractmethod
    def devices(self) -> DeviceSet:
        """The devices this driver provides (roles it does not provide are None)."""

    def attach_run_directory(self, directory: Path) -> None:
        """Called before the run starts with the run directory (e.g. to write a bus trace)."""

    def close(self) -> None:
        """Close the devices and the link; idempotent."""
        for device in self.devices.present().values():
            device.close()
