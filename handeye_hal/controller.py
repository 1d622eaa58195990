"""The :class:`Controller` interface and the optional :class:`LearnedState` capability."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from handeye_hal.errors import ConfigError
from handeye_hal.signal_families import SignalFamily
from handeye_hal.signals import Signal
from handeye_hal.types import Command, Observation, Reference, RigDescription

__all__ = ["Controller", "LearnedState"]


class Controller(ABC):
    """Decides a :class:`Command` from what is sensed and what is wanted, one tick at a time.

    A controller is built from a :class:`RigDescription` and its own keyword-only
    parameters; it never sees the plant. ``requires`` names the device roles it needs
    (a subset of {"robot", "camera", "valves", "gripper"}); the runner refuses a rig that
    lacks one, before anything starts. A camera controller reads the perception stage's
    features (``Observation.features``) and may still look at the frame.

    Every random choice, initial weights included, comes from the ``rng`` of
    :meth:`reset`, which the runner derives from the scenario seed: build learners in the
    first :meth:`reset`, not in ``__init__``.

    What the controller publishes each tick is declared once in :meth:`signals` and given
    by :meth:`diagnostics`; it is output only (never read back as state).

    Parameters
    ----------
    rig : RigDescription
        The rig to drive.
    """

    requires: frozenset[str] = frozenset()
    publishes: tuple[SignalFamily, ...] = ()
    """Signal families (:mod:`handeye_hal.signal_families`) among :meth:`signals`, for
    tasks that judge them (e.g. ``TARGET_TRACKING``)."""
    needs_reference: Mapping[str, str | None] = {}
    """The reference fields :meth:`step` reads, name -> unit (None: any unit, e.g. the
    joint vector ``q``); the task must declare each (``Task.reference_fields``), or the rig
    is refused when it is built (:mod:`handeye_hal.references`)."""
    conformance: Mapping[str, Any] = {}
    """How the conformance checker builds this controller's fake rig: ``joints`` (count),
    ``perception`` (label -> perceiver table, e.g. ``{"object": {"name": "blob"}}``),
    ``parameters`` (values for a quick check) and ``reference`` (field name -> value, for
    each named field in ``needs_reference``; the checker gives ``q``, ``dq``, ``ddq``
    itself, a slow sine)."""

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
        """Forget the episode (not learned knowledge) and take ``rng`` for any randomness.

        The first reset also draws what is learned later (e.g. initial weights) from
        ``rng``; later resets keep it.
        """

    @abstractmethod
    def step(self, observation: Observation, reference: Reference) -> Command:
        """Return the command for this tick; must not block longer than a control period."""

    def signals(self) -> tuple[Signal, ...]:
        """The signals :meth:`diagnostics` gives every tick (recorded as ``ctrl.<name>``)."""
        return ()

    def diagnostics(self) -> Mapping[str, ArrayLike]:
        """This tick's value of every declared signal (output only: never read back)."""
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
