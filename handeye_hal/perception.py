"""The perceive stage: :class:`Perceiver` plug-ins turn camera frames into declared features.

A scenario names its perceivers by label (``[perception.object]`` with ``name = "blob"``);
each tick the stage runs every perceiver on the newest frame, once per new frame, and
hands the features to the controller in ``Observation.features[label]``. Tasks get the
same stage at reset, so a goal image is measured by the very code the controller sees
with (:meth:`Perception.measure`). Features are recorded as ``features.<label>.<name>``.

A perceiver may *attend*: a controller that expects its target somewhere sends an
:class:`Attention` for that label in ``Command.attention``, and the perceiver searches
there first in the next new frame (the windowed searches of seed 002, section 2.4).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from handeye_hal.arrays import FloatArray, frozen_array
from handeye_hal.errors import UsageError
from handeye_hal.signals import Signal, check_values, qualified
from handeye_hal.types import Attention, CameraIntrinsics, Frame

__all__ = ["Attention", "Features", "Perception", "Perceiver"]

Features = Mapping[str, FloatArray]
"""One perceiver's output for one frame: feature name -> read-only array of its declared
shape (scalars have shape ())."""


class Perceiver(ABC):
    """Turns a frame into features it declares in :meth:`signals`.

    Subclasses take their parameters as keyword-only constructor arguments (the
    configuration schema, as for every plug-in) and implement :meth:`signals` and
    :meth:`_perceive`. ``attends`` says whether :class:`Attention` is used.
    """

    attends: bool = False
    reads: str = "frame"
    """What the perceiver measures: ``"frame"`` (the image) or ``"scene"`` (a
    feature-sensing camera's measurements on the frame, ``Frame.features``)."""
    conformance: Mapping[str, Any] = MappingProxyType({})
    """Parameters for the conformance checker, whose fake camera has 80 × 64 px frames."""

    def reset(self, camera: CameraIntrinsics, rng: np.random.Generator) -> None:
        """Start a run with frames of ``camera``; ``rng`` for any randomness.

        Subclasses that override this call ``super().reset(...)`` first.
        """
        self.camera = camera
        self.rng = rng

    @abstractmethod
    def signals(self) -> tuple[Signal, ...]:
        """The features this perceiver gives for every frame (name, unit, shape)."""

    @abstractmethod
    def _perceive(self, frame: Frame, attention: Attention | None) -> Mapping[str, Any]:
        """Measure ``frame``; return a value for every declared feature."""

    def perceive(self, frame: Frame, attention: Attention | None = None) -> Features:
        """Measure ``frame`` (looking first where ``attention`` says, if it attends)."""
        values = check_values(type(self).__name__, self.signals(),
                              self._perceive(frame, attention if self.attends else None))
        return MappingProxyType({k: frozen_array(v) for k, v in values.items()})


class Perception:
    """The perceive stage: labelled perceivers, each run once per new frame.

    Parameters
    ----------
    perceivers : mapping of str to Perceiver
        By label (the scenario's ``[perception.<label>]``).
    """

    def __init__(self, perceivers: Mapping[str, Perceiver] | None = None) -> None:
        self.perceivers = dict(perceivers or {})
        self._cache: dict[str, tuple[int, Features]] = {}

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(self.perceivers)

    def reset(self, camera: CameraIntrinsics | None, rng: np.random.Generator) -> None:
        """Reset every perceiver, each with its own stream split from ``rng``."""
        if self.perceivers and camera is None:
            raise ValueError("perceivers need a camera, and the rig has none")
        self._cache.clear()
        streams = rng.spawn(len(self.perceivers)) if self.perceivers else []
        for perceiver, stream in zip(self.perceivers.values(), streams, strict=True):
            if camera is None:
                raise UsageError("perceivers need a camera, and the rig has none")
            perceiver.reset(camera, stream)

    def signals(self) -> dict[str, tuple[Signal, ...]]:
        """Each label's declared features."""
        return {label: p.signals() for label, p in self.perceivers.items()}

    def qualified_signals(self) -> tuple[Signal, ...]:
        """All features as log signals ``features.<label>.<name>``."""
        return tuple(s for label, p in self.perceivers.items()
                     for s in qualified(f"features.{label}", p.signals()))

    def __call__(self, frame: Frame | None,
                 attention: Mapping[str, Attention] | None = None) -> dict[str, Features]:
        """The features of ``frame`` by label; a frame already seen is not measured again."""
        if frame is None or not self.perceivers:
            return {}
        attention = attention or {}
        out = {}
        for label, perceiver in self.perceivers.items():
            cached = self._cache.get(label)
            if cached is None or cached[0] != frame.sequence:
                cached = (frame.sequence, perceiver.perceive(frame, attention.get(label)))
                self._cache[label] = cached
            out[label] = cached[1]
        return out

    def measure(self, label: str, frame: Frame) -> Features:
        """Measure one frame with the perceiver ``label`` outside the loop (a task's goal
        image, say): no attention, not cached."""
        try:
            perceiver = self.perceivers[label]
        except KeyError:
            raise KeyError(f"no perceiver labelled {label!r} (the scenario has: "
                           f"{', '.join(self.perceivers) or 'none'})") from None
        return perceiver.perceive(frame)
