"""The :class:`Task` interface: references for the controller, metrics for the record."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.plant import Plant
from handeye_hal.types import Command, Observation, Reference, RigDescription

__all__ = ["Task"]


class Task(ABC):
    """What the run is for: a joint trajectory, random goals, a moving target...

    The task sees the ground truth of a simulated plant (for metrics and for placing goals
    in the scene); the controller never does. ``requires`` names the device roles the task
    needs, as for controllers; :meth:`reset` refuses a rig without them.
    """

    requires: frozenset[str] = frozenset()
    plant: str | None = None
    """Registered name of the one plant the task works with (it places things in that
    scene), or None for any rig with the ``requires`` roles."""
    plant_parameters: Mapping[str, object] = {}
    """Parameters that plant needs for this task (used by the conformance checker)."""

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None) -> None:
        """Start a new run on ``rig``; ``plant`` is None for hardware or remote plants.

        Subclasses that override this call ``super().reset(...)`` first.
        """
        missing = self.requires - rig.capabilities
        if missing:
            have = ", ".join(sorted(rig.capabilities)) or "nothing"
            raise ConfigError(f"{type(self).__name__} needs {', '.join(sorted(missing))} but "
                              f"the rig provides {have}")
        self.rig = rig
        self.scene = plant

    @abstractmethod
    def reference(self, t: float) -> Reference:
        """Return what is wanted at time ``t`` [s]."""

    def update(
        self,
        observation: Observation,
        reference: Reference,
        command: Command,
        truth: Mapping[str, FloatArray],
    ) -> None:
        """See the outcome of one tick (called after the controller acted)."""

    @property
    def finished(self) -> bool:
        """True when the task is over before the scenario's duration."""
        return False

    def signals(self) -> dict[str, float]:
        """Task signals to record each tick (same keys every tick), e.g. a goal number."""
        return {}

    @abstractmethod
    def metrics(self, log: Mapping[str, FloatArray]) -> dict[str, float]:
        """Return named scalar metrics from the run's log (columns by name, SI)."""

    def plot(self, log: Mapping[str, FloatArray], directory: Path) -> list[Path]:
        """Write task-specific PNG plots into ``directory``; return their paths."""
        return []
