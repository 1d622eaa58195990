"""Device interfaces: :class:`Robot`, :class:`Camera`, :class:`PressureValve`, :class:`Gripper`.

Each public method checks state, shapes and ranges once, then calls a private hook that a
plug-in implements (the pattern of python-can's ``BusABC.recv`` / ``_recv_internal``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from handeye_hal.arrays import FloatArray, as_vector
from handeye_hal.errors import DeviceOperationError, SafetyLimitError
from handeye_hal.lifecycle import Lifecycle
from handeye_hal.types import (
    CameraIntrinsics,
    CommandMode,
    Frame,
    JointCommand,
    JointLimits,
    JointState,
    PressureState,
    ValveStatus,
)

__all__ = ["Camera", "Gripper", "PressureValve", "Robot"]


class Robot(Lifecycle, ABC):
    """A set of joints that can be sensed and, in the modes it supports, commanded.

    Subclasses implement :meth:`_read_state` and, when ``command_modes`` is not empty,
    :meth:`_command`. Read-only encoders (e.g. a pneumatic arm driven through its valves)
    offer no command modes.
    """

    @property
    @abstractmethod
    def joint_names(self) -> tuple[str, ...]:
        """Names of the joints, in the order of every joint vector."""

    @property
    @abstractmethod
    def joint_limits(self) -> JointLimits:
        """Position range and speed limit of each joint."""

    @property
    def joint_units(self) -> tuple[str, ...]:
        """SI unit of each joint position: "rad" (revolute, the default) or "m" (prismatic)."""
        return ("rad",) * self.n_joints

    @property
    def command_modes(self) -> frozenset[CommandMode]:
        """Command modes :meth:`command` accepts; empty for a read-only robot."""
        return frozenset()

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def read_state(self) -> JointState:
        """Return the current joint state (positions [rad or m], velocities)."""
        self.require_active("read_state")
        state = self._read_state()
        if state.q.shape != (self.n_joints,):
            raise DeviceOperationError(
                f"{self.name!r} returned q of shape {state.q.shape}, expected ({self.n_joints},)"
            )
        return state

    def command(self, command: JointCommand) -> None:
        """Send a joint command after checking mode, shape, finiteness and limits.

        Raises
        ------
        DeviceOperationError
            The robot does not support ``command.mode``.
        SafetyLimitError
            A value is not finite, a position is outside the joint range or a velocity or
            acceleration above the joint's limit. Nothing is sent.
        """
        self.require_active("command")
        if command.mode not in self.command_modes:
            supported = sorted(m.value for m in self.command_modes) or ["none"]
            raise DeviceOperationError(
                f"{self.name!r} does not accept {command.mode.value} commands "
                f"(supported: {', '.join(supported)})"
            )
        values = _checked(command.values, self.n_joints, f"{self.name} {command.mode.value}")
        limits = self.joint_limits
        if command.mode is CommandMode.POSITION:
            bad = ~limits.contains(values)
            if np.any(bad):
                i = int(np.argmax(bad))
                raise SafetyLimitError(
                    f"position set-point {values[i]:.6g} outside "
                    f"[{limits.lower[i]:.6g}, {limits.upper[i]:.6g}] for joint "
                    f"{self.joint_names[i]!r} of {self.name!r}; clip it to the joint range"
                )
        elif command.mode in (CommandMode.VELOCITY, CommandMode.ACCELERATION):
            what = command.mode.value
            limit = limits.bound(command.mode)
            bad = np.abs(values) > limit
            if np.any(bad):
                i = int(np.argmax(bad))
                raise SafetyLimitError(
                    f"{what} set-point {values[i]:.6g} above the limit "
                    f"{limit[i]:.6g} for joint {self.joint_names[i]!r} "
                    f"of {self.name!r}; scale it down"
                )
        self._command(JointCommand(command.mode, values))

    @abstractmethod
    def _read_state(self) -> JointState:
        """Read the joints (the device is active)."""

    def _command(self, command: JointCommand) -> None:
        """Execute a validated command; overridden by robots with command modes."""
        raise DeviceOperationError(f"{self.name!r} accepts no joint commands")


class Camera(Lifecycle, ABC):
    """A camera returning timestamped 8-bit frames."""

    @property
    @abstractmethod
    def intrinsics(self) -> CameraIntrinsics:
        """Image size, camera matrix, distortion and frame period."""

    def capture(self) -> Frame:
        """Return the newest frame; equal ``sequence`` numbers mean no new frame yet."""
        self.require_active("capture")
        frame = self._capture()
        expected = self.intrinsics.image_shape
        if frame.image.shape != expected:
            raise DeviceOperationError(
                f"{self.name!r} returned an image of shape {frame.image.shape}, "
                f"expected {expected}"
            )
        return frame

    @abstractmethod
    def _capture(self) -> Frame:
        """Return the newest frame (the device is active)."""


class PressureValve(Lifecycle, ABC):
    """A set of pressure-controlled valve channels (e.g. the two tubes of each joint)."""

    @property
    @abstractmethod
    def channel_names(self) -> tuple[str, ...]:
        """Channel names, in the order of every pressure vector, e.g. ``"j1.agonist"``."""

    @property
    @abstractmethod
    def pressure_range(self) -> tuple[float, float]:
        """(lowest, highest) accepted set-point [Pa]; the highest is the supply pressure."""

    @property
    @abstractmethod
    def resolution_bits(self) -> int:
        """Set-point resolution [bit], e.g. 11 for the SoftArm's servo-drive units."""

    @property
    def n_channels(self) -> int:
        return len(self.channel_names)

    def set_pressures(self, pressures: Sequence[float] | FloatArray) -> None:
        """Send pressure set-points [Pa], shape (n_channels,).

        Raises
        ------
        SafetyLimitError
            A set-point is NaN, infinite or outside :attr:`pressure_range`; nothing is sent.
        """
        self.require_active("set_pressures")
        p = _checked(pressures, self.n_channels, f"{self.name} pressure set-points")
        low, high = self.pressure_range
        bad = (p < low) | (p > high)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise SafetyLimitError(
                f"pressure set-point {p[i]:.6g} Pa outside [{low:.6g}, {high:.6g}] Pa for "
                f"channel {self.channel_names[i]!r}; clip set-points to the valve's "
                "pressure_range"
            )
        self._write_pressures(p)

    def read_pressures(self) -> PressureState:
        """Return the measured pressures [Pa], shape (n_channels,)."""
        self.require_active("read_pressures")
        state = self._read_pressures()
        if state.p.shape != (self.n_channels,):
            raise DeviceOperationError(
                f"{self.name!r} returned pressures of shape {state.p.shape}, expected "
                f"({self.n_channels},)")
        return state

    def status(self) -> ValveStatus:
        """Return the device state, active faults and clamping flags."""
        self.require_active("status")
        return self._status()

    @abstractmethod
    def _write_pressures(self, pressures: FloatArray) -> None:
        """Send validated set-points [Pa]."""

    @abstractmethod
    def _read_pressures(self) -> PressureState:
        """Read the pressures [Pa]."""

    @abstractmethod
    def _status(self) -> ValveStatus:
        """Read the device status."""


class Gripper(Lifecycle, ABC):
    """An optional end-effector capability: grip (e.g. magnet on) or release."""

    @property
    @abstractmethod
    def active(self) -> bool:
        """Whether the gripper currently holds (magnet on)."""

    def set_active(self, active: bool) -> None:
        """Grip (True) or release (False)."""
        self.require_active("set_active")
        self._set_active(bool(active))

    @abstractmethod
    def _set_active(self, active: bool) -> None:
        """Switch the gripper."""


def _checked(values: object, length: int, name: str) -> FloatArray:
    try:
        return as_vector(values, length, name)
    except ValueError as exc:
        raise SafetyLimitError(f"{exc}; nothing was sent") from exc
