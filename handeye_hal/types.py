"""Frozen data that crosses the interfaces. Every quantity is SI; shapes are documented.

Arrays handed in are copied into read-only float64 arrays, so a value cannot change after
it was sensed or commanded.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handeye_hal.arrays import FloatArray, frozen_array
from handeye_hal.description import RigDescription

__all__ = [
    "Attention",
    "CameraIntrinsics",
    "Command",
    "CommandMode",
    "Frame",
    "JointCommand",
    "JointLimits",
    "JointState",
    "Observation",
    "PressureState",
    "Reference",
    "RigDescription",
    "ValveState",
    "ValveStatus",
]


def _freeze(obj: Any, name: str, shape: tuple[int, ...] | None = None) -> None:
    object.__setattr__(obj, name, frozen_array(getattr(obj, name), shape, name))


class CommandMode(enum.Enum):
    """How a robot interprets the values of a :class:`JointCommand`."""

    POSITION = "position"
    """Interruptible position set-point [rad or m]: a new one replaces the current motion."""
    VELOCITY = "velocity"
    """Joint velocity [rad/s or m/s]."""
    ACCELERATION = "acceleration"
    """Joint acceleration [rad/s² or m/s²], held until the next command (seed 000, ch. 5)."""


@dataclass(frozen=True)
class JointLimits:
    """Range and speed limit of each joint.

    Attributes
    ----------
    lower, upper : ndarray, shape (n_joints,)
        Position range [rad for revolute, m for prismatic joints].
    max_velocity : ndarray, shape (n_joints,)
        Largest speed the joint can be commanded [rad/s or m/s]; ``inf`` when unbounded.
    max_acceleration : ndarray, shape (n_joints,), or None
        Largest acceleration the joint can be commanded [rad/s² or m/s²]; None (the
        default) for unbounded.
    """

    lower: FloatArray
    upper: FloatArray
    max_velocity: FloatArray
    max_acceleration: FloatArray | None = None

    def __post_init__(self) -> None:
        _freeze(self, "lower")
        n = self.lower.shape
        _freeze(self, "upper", n)
        _freeze(self, "max_velocity", n)
        if self.max_acceleration is None:
            object.__setattr__(self, "max_acceleration", np.full(n, np.inf))
        _freeze(self, "max_acceleration", n)
        if np.any(self.upper < self.lower):
            raise ValueError(f"joint limits: upper {self.upper} below lower {self.lower}")

    def bound(self, mode: CommandMode) -> FloatArray:
        """The largest magnitude a ``VELOCITY`` or ``ACCELERATION`` command may ask for."""
        if mode is CommandMode.VELOCITY:
            return self.max_velocity
        if mode is CommandMode.ACCELERATION:
            assert self.max_acceleration is not None  # (filled in by __post_init__)
            return self.max_acceleration
        raise ValueError(f"{mode.value} commands are bounded by the range (contains)")

    def contains(self, q: FloatArray) -> NDArray[np.bool_]:
        """Return which entries of ``q`` (shape (n_joints,)) lie inside the range."""
        return (q >= self.lower) & (q <= self.upper)


@dataclass(frozen=True)
class JointState:
    """Sensed joint state.

    Attributes
    ----------
    t : float
        Time of the measurement [s] on the run's clock.
    q : ndarray, shape (n_joints,)
        Joint positions [rad or m].
    dq : ndarray, shape (n_joints,)
        Joint velocities [rad/s or m/s]; NaN where the device cannot measure them.
    """

    t: float
    q: FloatArray
    dq: FloatArray

    def __post_init__(self) -> None:
        _freeze(self, "q")
        _freeze(self, "dq", self.q.shape)


@dataclass(frozen=True)
class JointCommand:
    """A joint-space command.

    Attributes
    ----------
    mode : CommandMode
    values : ndarray, shape (n_joints,)
        Set-points in the unit of ``mode``.
    """

    mode: CommandMode
    values: FloatArray

    def __post_init__(self) -> None:
        _freeze(self, "values")


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole model of a camera, with its frame rate.

    Attributes
    ----------
    width, height : int
        Image size [px].
    K : ndarray, shape (3, 3)
        Camera matrix in pixels (fx, fy on the diagonal, principal point in the last column).
    distortion : ndarray, shape (k,)
        Radial distortion coefficients (k1, k2, ...) of ``r_d = r (1 + k1 r^2 + k2 r^4 ...)``
        with r in pixels; empty when none.
    frame_period : float
        Time between frames [s].
    channels : int
        1 for grey images of shape (H, W), 3 for colour images of shape (H, W, 3).
    """

    width: int
    height: int
    K: FloatArray
    distortion: FloatArray = field(default_factory=lambda: np.zeros(0))
    frame_period: float = 0.04
    channels: int = 1

    def __post_init__(self) -> None:
        _freeze(self, "K", (3, 3))
        _freeze(self, "distortion")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera size must be positive, got {self.width}x{self.height} px")
        if self.frame_period <= 0:
            raise ValueError(f"frame_period must be > 0 s, got {self.frame_period}")
        if self.channels not in (1, 3):
            raise ValueError(f"channels must be 1 or 3, got {self.channels}")

    @property
    def image_shape(self) -> tuple[int, ...]:
        """Shape of the images this camera returns: (H, W) or (H, W, 3)."""
        if self.channels == 1:
            return (self.height, self.width)
        return (self.height, self.width, 3)


@dataclass(frozen=True)
class Frame:
    """One camera image.

    Attributes
    ----------
    t : float
        Exposure time [s] on the run's clock.
    image : ndarray of uint8, shape (H, W) or (H, W, 3)
        Read-only pixels.
    sequence : int
        Frame counter, increasing by one per new frame; equal values mean the same frame.
    features : mapping of str to array
        What a feature-sensing camera measured of the scene instead of imaging it (a
        declared condition of the rig, e.g. OSCAR's ``sensor = "features"``: the object's
        exact projected ``centre`` [px from the image centre], ``area`` [px^2], ``visible``
        and ``complete``); read by perceivers that say they read the scene (perceiver
        ``scene``). Empty for an ordinary camera.
    """

    t: float
    image: NDArray[np.uint8]
    sequence: int
    features: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        image = np.array(self.image, dtype=np.uint8)
        image.setflags(write=False)
        object.__setattr__(self, "image", image)
        # a plain dict of read-only arrays (a frame pickles and deep-copies as before)
        object.__setattr__(self, "features", {str(k): frozen_array(v)
                                              for k, v in self.features.items()})


@dataclass(frozen=True)
class Attention:
    """Where a perceiver should look first in the next frame.

    Attributes
    ----------
    centre : ndarray, shape (2,)
        Expected image position [px] relative to the image centre (x right, y down).
    """

    centre: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", frozen_array(self.centre, (2,), "centre"))


@dataclass(frozen=True)
class PressureState:
    """Measured pressures of a valve set.

    Attributes
    ----------
    t : float
        Time of the measurement [s].
    p : ndarray, shape (n_channels,)
        Gauge pressure per channel [Pa].
    """

    t: float
    p: FloatArray

    def __post_init__(self) -> None:
        _freeze(self, "p")


class ValveState(enum.Enum):
    """Device state of a servo-valve unit (the CiA 408 state machine)."""

    DISABLED = "disabled"
    HOLD = "hold"
    ACTIVE = "active"
    FAULT = "fault"


@dataclass(frozen=True)
class ValveStatus:
    """Status of a valve set.

    Attributes
    ----------
    state : ValveState
    faults : tuple of str
        Human-readable active faults (empty when healthy).
    clamped : tuple of bool, length n_channels
        Whether the last set-point of a channel was clamped by the device.
    """

    state: ValveState
    faults: tuple[str, ...] = ()
    clamped: tuple[bool, ...] = ()


@dataclass(frozen=True)
class Observation:
    """What the controller senses at one tick; a field is None when the rig lacks the device."""

    t: float
    joints: JointState | None = None
    frame: Frame | None = None
    pressures: PressureState | None = None
    features: Mapping[str, Mapping[str, FloatArray]] = field(
        default_factory=lambda: MappingProxyType({}))
    """The perception stage's output for ``frame``: label -> feature name -> array."""


@dataclass(frozen=True)
class Reference:
    """What the task wants at one tick: typed fields the task declares
    (:meth:`~handeye_hal.task.Task.reference_fields`, name, unit, shape, meaning).

    Attributes
    ----------
    t : float
        Time [s].
    q, dq, ddq : ndarray, shape (n_joints,), or None
        Desired joint trajectory [rad, rad/s, rad/s^2; m for prismatic joints] when the task
        is joint-space (declared as the fields ``q``, ``dq``, ``ddq``).
    fields : mapping of str to ndarray
        Every other declared field by name, e.g. ``goal_position`` (2,) [px]; read one as
        ``reference["goal_position"]``. NaN where the task has no value this tick.
    """

    t: float
    q: FloatArray | None = None
    dq: FloatArray | None = None
    ddq: FloatArray | None = None
    fields: Mapping[str, Any] = field(default_factory=dict)
    """Given as numbers or arrays, kept as read-only float arrays (read them with
    ``reference[name]``)."""

    def __post_init__(self) -> None:
        for name in ("q", "dq", "ddq"):
            if getattr(self, name) is not None:
                _freeze(self, name)
        object.__setattr__(self, "fields", {name: frozen_array(value, name=name)
                                            for name, value in self.fields.items()})

    def __getitem__(self, name: str) -> FloatArray:
        try:
            value: FloatArray = self.fields[name]  # frozen in __post_init__
            return value
        except KeyError:
            raise KeyError(f"the reference has no field {name!r} (it has: "
                           f"{', '.join(self.fields) or 'none'}); declare it in the task's "
                           "reference_fields() and the controller's needs_reference") from None

    def __contains__(self, name: object) -> bool:
        return name in self.fields


@dataclass(frozen=True)
class Command:
    """What the controller asks for at one tick; None leaves that device untouched.

    Attributes
    ----------
    joints : JointCommand or None
    pressures : ndarray, shape (n_channels,), or None
        Pressure set-points [Pa].
    gripper_active : bool or None
        Grip (True) or release (False).
    attention : mapping of str to Attention
        Where the perceivers (by label) should look first in the next frame.
    """

    joints: JointCommand | None = None
    pressures: FloatArray | None = None
    gripper_active: bool | None = None
    attention: Mapping[str, Attention] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        if self.pressures is not None:
            _freeze(self, "pressures")
        object.__setattr__(self, "attention", MappingProxyType(dict(self.attention)))
