"""The :class:`Task` interface: it directs the world, gives references, then judges.

In every tick the task acts twice, in fixed places (docs/architecture.md):

``direct(t)``
    before anything is sensed: the only place where the world is scripted (objects
    placed, the arm moved to a new start, the camera turned in the hand).
``judge(observation, reference, command, truth)``
    after the controller acted: the task observes (ground truth included) and publishes
    what it saw in its declared signals; it changes nothing.

Its metrics are a pure function of the run's log and the task's parameters
(:meth:`metrics`), so a finished run directory can be scored again
(``handeye metrics RUN_DIR``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.plant import Plant
from handeye_hal.runlog import RunLog
from handeye_hal.signal_families import SignalFamily
from handeye_hal.signals import Signal
from handeye_hal.types import Command, Observation, Reference, RigDescription

__all__ = ["STANDARD_SIGNALS", "Task"]

STANDARD_SIGNALS = frozenset({"t", "q", "dq", "q_ref", "u", "p", "p_cmd", "frame.sequence",
                              "frame.t", "events", "truth.", "features.", "ref."})
"""What every task may read from a log without declaring it: the runner's own signals,
the plant's ground truth, the perception stage's features and the task's own reference
fields."""


class Task(ABC):
    """What the run is for: a joint trajectory, random goals, a moving target...

    The task sees the ground truth of a simulated plant (to place goals in the scene and to
    judge); the controller never does. ``requires`` names the device roles the task needs,
    as for controllers; :meth:`reset` refuses a rig without them. ``reads`` names the
    signals of other plug-ins (``ctrl.<name>``) its metrics use; any other read of them
    fails (:class:`~handeye_hal.runlog.UndeclaredSignalError`).
    """

    requires: frozenset[str] = frozenset()
    reads: frozenset[str] = frozenset()
    judges: SignalFamily | None = None
    """A signal family the controller must publish (:mod:`handeye_hal.signal_families`);
    its members are readable as ``reads`` are, and a controller that does not publish it
    is refused when the rig is built."""
    plant: str | None = None
    """Registered name of the one plant the task works with (it places things in that
    scene), or None for any rig with the ``requires`` roles."""
    plant_parameters: Mapping[str, object] = {}
    """Parameters that plant needs for this task (used by the conformance checker)."""
    conformance: Mapping[str, Any] = {}
    """How the conformance checker runs the task: ``perception`` (label -> perceiver
    table), ``parameters`` (values for a quick check), ``duration`` and ``period`` [s]."""

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        """Start a new run on ``rig``; ``plant`` is None for hardware or remote plants.

        ``perception`` is the run's perceive stage (to measure a goal image with the
        controller's own perceivers). Subclasses that override this call
        ``super().reset(...)`` first.
        """
        missing = self.requires - rig.capabilities
        if missing:
            have = ", ".join(sorted(rig.capabilities)) or "nothing"
            raise ConfigError(f"{type(self).__name__} needs {', '.join(sorted(missing))} but "
                              f"the rig provides {have}")
        self.rig = rig
        self.scene = plant
        self.perception = perception or Perception()

    def direct(self, t: float) -> None:
        """Script the world at time ``t`` [s], before it is sensed (the default: nothing)."""

    @abstractmethod
    def reference(self, t: float) -> Reference:
        """Return what is wanted at time ``t`` [s]."""

    def judge(self, observation: Observation, reference: Reference, command: Command,
              truth: Mapping[str, FloatArray]) -> None:
        """See the outcome of one tick (after the controller acted); change nothing."""

    @property
    def finished(self) -> bool:
        """True when the task is over before the scenario's duration."""
        return False

    reward_description: str = ""
    """What :meth:`reward` is, with its unit (docs of the Gymnasium adapter list them)."""

    def reward(self, observation: Observation, reference: Reference,
               truth: Mapping[str, FloatArray]) -> float:
        """The reward of the tick just judged (the Gymnasium adapter's); every shipped
        task declares one (``reward_description``), a task of an open-loop measurement
        rewards 0."""
        raise NotImplementedError(f"{type(self).__name__} declares no reward: the "
                                  "Gymnasium adapter needs one (Task.reward)")

    def reference_fields(self) -> tuple[Signal, ...]:
        """The fields of every :meth:`reference` this task gives, declared like signals
        (name, unit, shape, meaning), valid after :meth:`reset`. ``q``, ``dq`` and ``ddq``
        name the joint-space slots (shape (n_joints,)); any other name is an entry of
        ``Reference.fields``, logged as ``ref.<name>``. Every declared field is given every
        tick (NaN where there is no value); episode or trial changes are fields too, never
        inferred from other values. The default: none."""
        return ()

    def signals(self) -> tuple[Signal, ...]:
        """The signals :meth:`diagnostics` gives every tick (recorded as ``task.<name>``)."""
        return ()

    def diagnostics(self) -> Mapping[str, ArrayLike]:
        """This tick's value of every declared signal."""
        return {}

    @abstractmethod
    def metrics(self, log: RunLog) -> dict[str, float]:
        """Named scalar metrics, a pure function of ``log`` and the task's parameters."""

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        """Write task-specific PNG plots into ``directory``; return their paths."""
        return []

    def write_data(self, log: RunLog, directory: Path) -> list[Path]:
        """Write the run's data products for later runs into ``directory`` (``data/`` of
        the run directory) in open formats, from ``log`` alone (so ``handeye metrics``
        can write them again); return their paths. The default: none."""
        return []
