"""The :class:`Controller` interface and the optional :class:`LearnedState` capability."""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from handeye_hal.errors import ConfigError
from handeye_hal.types import Command, Observation, Reference, RigDescription

__all__ = ["Controller", "LearnedState"]


class Controller(ABC):
    """Decides a :class:`Command` from what is sensed and what is wanted, one tick at a time.

    A controller is built from a :class:`RigDescription` and its own keyword-only
    parameters; it never sees the plant. ``requires`` names the device roles it needs
    (a subset of {"robot", "camera", "valves", "gripper"}); the runner refuses a rig that
    lacks one, before anything starts.

    Parameters
    ----------
    rig : RigDescription
        The rig to drive.
    """

    requires: frozenset[str] = frozenset()

    def __init__(self, rig: RigDescription) -> None:
        missing = self.requires - rig.capabilities
        if missing:
            have = ", ".join(sorted(rig.capabilities)) or "nothing"
            raise ConfigError(
                f"{type(self).__name__} needs {', '.join(sorted(missing))} but the rig "
                f"provides {have}; choose a plant or drivers that provide them"
            )
        self.rig = rig

    @abstractmethod
    def reset(self, rng: np.random.Generator) -> None:
        """Forget the episode (not learned knowledge) and take ``rng`` for any randomness."""

    @abstractmethod
    def step(self, observation: Observation, reference: Reference) -> Command:
        """Return the command for this tick; must not block longer than a control period."""

    def diagnostics(self) -> dict[str, float]:
        """Internal signals to record each tick (same keys every tick), e.g. errors, gains."""
        return {}

    def close(self) -> None:
        """Stop background work (learners) and release resources; idempotent."""


class LearnedState(ABC):
    """Capability of learning controllers: save and load what was learned, in open formats.

    Implementations write JSON and ``.npz`` (loaded with ``allow_pickle=False``), never pickle.
    """

    @abstractmethod
    def save_learned(self, directory: Path) -> None:
        """Write the learned state into ``directory`` (created if missing)."""

    @abstractmethod
    def load_learned(self, directory: Path) -> None:
        """Load a state written by :meth:`save_learned`."""
