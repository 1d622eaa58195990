"""What a controller may know about its rig: :class:`RigDescription`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING

from handeye_hal.errors import ConfigError
from handeye_hal.signals import Signal

if TYPE_CHECKING:  # annotations only: handeye_hal.types re-exports this class
    from handeye_hal.types import CameraIntrinsics, CommandMode, JointLimits

__all__ = ["RigDescription"]


@dataclass(frozen=True)
class RigDescription:
    """What a controller may know about the rig it drives, built from the device interfaces.

    Attributes
    ----------
    control_period : float
        Time between controller steps [s].
    joint_names : tuple of str
        Empty when the rig has no robot.
    joint_limits : JointLimits or None
    command_modes : frozenset of CommandMode
        Joint command modes the robot accepts (empty for read-only encoders).
    valve_channels : tuple of str
        Pressure channel names, empty when the rig has no valves.
    pressure_range : tuple of float
        (lowest, highest) set-point [Pa]; (0, 0) without valves.
    pressure_bits : int
        Set-point resolution of the valves [bit]; 0 without valves.
    camera : CameraIntrinsics or None
    has_gripper : bool
        Whether ``Command.gripper_active`` is honoured.
    features : mapping of str to tuple of Signal
        The perception stage's labels and the features each gives
        (``Observation.features[label][name]``).
    """

    control_period: float
    joint_names: tuple[str, ...] = ()
    joint_limits: JointLimits | None = None
    command_modes: frozenset[CommandMode] = frozenset()
    valve_channels: tuple[str, ...] = ()
    pressure_range: tuple[float, float] = (0.0, 0.0)
    pressure_bits: int = 0
    camera: CameraIntrinsics | None = None
    has_gripper: bool = False
    features: Mapping[str, tuple[Signal, ...]] = field(
        default_factory=lambda: MappingProxyType({}))

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_channels(self) -> int:
        return len(self.valve_channels)

    @property
    def capabilities(self) -> frozenset[str]:
        """The device roles present: a subset of {"robot", "camera", "valves", "gripper"}."""
        present = {
            "robot": bool(self.joint_names),
            "camera": self.camera is not None,
            "valves": bool(self.valve_channels),
            "gripper": self.has_gripper,
        }
        return frozenset(name for name, ok in present.items() if ok)

    def require_features(self, owner: str, label: str, names: tuple[str, ...],
                         example: str = "blob") -> None:
        """Raise a clear error unless the perceiver ``label`` gives the features ``names``.

        ``example`` names a perceiver plug-in that would, for the message's fix.
        """
        if label not in self.features:
            have = ", ".join(self.features) or "none"
            raise ConfigError(
                f"{owner} reads the features {', '.join(names)} of a perceiver labelled "
                f"{label!r}, and the scenario has {have}; add a [perception.{label}] table "
                f"(e.g. name = {example!r})")
        given = {s.name for s in self.features[label]}
        missing = [n for n in names if n not in given]
        if missing:
            raise ConfigError(
                f"{owner} reads the features {', '.join(missing)} of perceiver {label!r}, "
                f"which gives only {', '.join(sorted(given)) or 'none'}; choose a perceiver "
                f"that gives them (e.g. {example!r})", path=f"perception.{label}")
