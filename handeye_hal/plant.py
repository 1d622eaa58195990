"""The :class:`Plant` interface: a simulated world that owns its devices, and :class:`DeviceSet`."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.devices import Camera, Gripper, PressureValve, Robot
from handeye_hal.errors import ConfigError
from handeye_hal.signals import Signal
from handeye_hal.types import Observation, RigDescription

__all__ = ["Adjustable", "DeviceSet", "Plant", "Steppable", "check_adjustment"]


@dataclass(frozen=True)
class Adjustable:
    """A quantity a plant lets scenarios and tasks change during a run.

    Attributes
    ----------
    unit : str
        SI unit (``"kg"``, ``"rad"``; ``"1"`` for a switch, 0 or 1).
    description : str
    low, high : float
        Accepted range (inclusive).
    """

    unit: str
    description: str
    low: float
    high: float


def check_adjustment(owner: str, adjustable: Mapping[str, Adjustable], name: str,
                     value: float) -> None:
    """Raise :class:`ConfigError` unless ``name`` is adjustable and ``value`` in its range."""
    if name not in adjustable:
        raise ConfigError(f"{owner} cannot adjust {name!r} during a run; it offers "
                          f"{', '.join(sorted(adjustable)) or 'nothing'}")
    quantity = adjustable[name]
    if not (np.isfinite(value) and quantity.low <= value <= quantity.high):
        raise ConfigError(f"{name} = {value!r} {quantity.unit} is outside "
                          f"[{quantity.low:g}, {quantity.high:g}] {quantity.unit} "
                          f"({quantity.description})")


@dataclass(frozen=True)
class DeviceSet:
    """The devices of a rig, by role; a role is None when the rig lacks it."""

    robot: Robot | None = None
    camera: Camera | None = None
    valves: PressureValve | None = None
    gripper: Gripper | None = None

    def overridden_by(self, other: DeviceSet) -> DeviceSet:
        """Return this set with every role that ``other`` provides replaced by ``other``'s."""
        changes = {
            role: getattr(other, role)
            for role in ("robot", "camera", "valves", "gripper")
            if getattr(other, role) is not None
        }
        return replace(self, **changes)

    def present(self) -> dict[str, Any]:
        """Return the roles that are filled, as a name -> device mapping."""
        return {
            role: device
            for role in ("robot", "camera", "valves", "gripper")
            if (device := getattr(self, role)) is not None
        }

    def observe(self, t: float) -> Observation:
        """Sense every device present (the *sense* step of a tick) at time ``t`` [s]."""
        return Observation(
            t=t,
            joints=self.robot.read_state() if self.robot else None,
            frame=self.camera.capture() if self.camera else None,
            pressures=self.valves.read_pressures() if self.valves else None,
        )

    def describe(self, control_period: float,
                 features: Mapping[str, tuple[Signal, ...]] | None = None) -> RigDescription:
        """Build the :class:`RigDescription` a controller is given; ``features`` are the
        perception stage's labels and their declared features."""
        robot, valves = self.robot, self.valves
        return RigDescription(
            control_period=control_period,
            joint_names=robot.joint_names if robot else (),
            joint_limits=robot.joint_limits if robot else None,
            command_modes=robot.command_modes if robot else frozenset(),
            valve_channels=valves.channel_names if valves else (),
            pressure_range=valves.pressure_range if valves else (0.0, 0.0),
            pressure_bits=valves.resolution_bits if valves else 0,
            camera=self.camera.intrinsics if self.camera else None,
            has_gripper=self.gripper is not None,
            features=MappingProxyType(dict(features or {})),
        )


LINK_PREFIX = "link/"
"""The prefix of the pose names of an arm's links (:meth:`Plant.poses`)."""


class Steppable(ABC):
    """Something the simulated clock advances: a plant, or a lock-step hardware link."""

    @abstractmethod
    def step(self, dt: float) -> None:
        """Advance by ``dt`` seconds."""


class Plant(Steppable):
    """A simulated world: it owns its devices, steps time and knows the ground truth.

    Ground truth (``truth()``) is for tasks and metrics only; the runner never hands it to a
    controller. Implementations raise :class:`~handeye_hal.errors.SimulationDivergedError`
    from :meth:`step` when the state becomes non-finite or leaves its physical range.
    """

    @property
    @abstractmethod
    def time(self) -> float:
        """Simulated time [s] since the last reset."""

    @property
    @abstractmethod
    def devices(self) -> DeviceSet:
        """The plant's devices (not yet activated)."""

    @abstractmethod
    def reset(self, seed: int | None = None) -> None:
        """Return to the initial state; ``seed`` re-seeds every noise source."""

    @abstractmethod
    def step(self, dt: float) -> None:
        """Advance the simulation by ``dt`` seconds with the current device inputs."""

    @abstractmethod
    def get_state(self) -> Mapping[str, FloatArray]:
        """Return a snapshot of the complete state (arrays, safe to store as ``.npz``)."""

    @abstractmethod
    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        """Restore a snapshot returned by :meth:`get_state`."""

    @property
    def stochastic(self) -> bool:
        """Whether the seed of :meth:`reset` changes anything (a noise source is on).

        The conformance checker holds a plant to it: a stochastic plant must behave
        differently for another seed, a deterministic one identically."""
        return True

    adjustable: Mapping[str, Adjustable] = MappingProxyType({})
    """The quantities :meth:`adjust` can change during a run (scenario events, tasks)."""

    described_at_connection: bool = False
    """Whether the class cannot say what its instances offer (adjustable quantities, scene
    capabilities) before one is built and connected, as a served plant: the scenario's
    events are then checked when the rig is built, not when the file is read."""

    truth_waits_for_step: bool = False
    """Whether commands change :meth:`truth` only when the plant steps (set-points act on
    the next step; nothing moves, drops or switches at the command itself). A served
    plant that says so sends its truth with the readings, which saves a round trip a tick;
    the plant checker holds a plant to it."""

    scene: frozenset[str] = frozenset()
    """The scene capabilities the plant offers tasks (:mod:`handeye_hal.scene`: e.g.
    ``place_object``), each implemented by its protocol's methods."""

    def signals(self) -> tuple[Signal, ...]:
        """The ground-truth quantities :meth:`truth` gives (recorded as ``truth.<name>``)."""
        return ()

    def poses(self) -> dict[str, FloatArray]:
        """Named ground-truth poses (4, 4) in the plant's base frame [m], for viewers
        (MCAP's ``/tf``); none by default. Poses named ``link/<name>`` (:data:`LINK_PREFIX`),
        in order from the base, are the arm's links: viewers draw the arm through them."""
        return {}

    def truth(self) -> dict[str, FloatArray]:
        """Ground-truth quantities by name (arrays, SI), for tasks and metrics only."""
        return {}

    def report(self) -> dict[str, Any]:
        """What the plant has to say about the run, for its manifest (a served plant: the
        link's requests, late replies and round-trip times); nothing by default."""
        return {}

    def adjust(self, name: str, value: float) -> None:
        """Change the quantity ``name`` (one of :attr:`adjustable`) to ``value`` (SI) now.

        Raises
        ------
        ConfigError
            ``name`` is not adjustable, or ``value`` is outside its range.
        """
        check_adjustment(type(self).__name__, self.adjustable, name, value)
        self._adjust(name, float(value))

    def _adjust(self, name: str, value: float) -> None:
        """Apply a checked adjustment; plants with :attr:`adjustable` quantities override."""
        raise ConfigError(f"{type(self).__name__} lists {name!r} as adjustable but does "
                          "not implement _adjust")

    def close(self) -> None:
        """Close every device the plant owns; idempotent."""
        for device in self.devices.present().values():
            device.close()

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def copy_state(state: Mapping[str, Any]) -> dict[str, FloatArray]:
    """Deep-copy a snapshot so later simulation cannot alter it."""
    return {key: np.array(value, dtype=float) for key, value in state.items()}
