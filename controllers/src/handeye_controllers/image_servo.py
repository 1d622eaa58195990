"""What image-space servo controllers share: the goal, the wanted motion, the actuation set.

Tasks that move a tracked image target say so in two reference fields (:data:`GOAL_FIELDS`):
``target_index`` k and ``desired_position`` (x*, y*): bring target ``k`` of the
``template`` perceiver to (x*, y*) [px from the image centre].
The wanted image motion for one frame is a fraction ``gain`` of the error, at most
``max_motion`` px long (the pre-training moves' range). Actuations stay in the
non-redundant set of seed 003, eq. 15 (one chamber unactuated: the lowest is subtracted)
within the valves' range.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.types import Reference

__all__ = ["GOAL_FIELDS", "TARGET_FEATURES", "ImageGoal", "finite", "non_redundant",
           "wanted_motion"]

GOAL_FIELDS = MappingProxyType({"target_index": "1", "desired_position": "px"})
"""The reference fields an image servo reads (its ``needs_reference``), with their units."""

TARGET_FEATURES = ("motion", "targets", "target_visible")
"""The features of a ``template`` perceiver with targets that the controllers read."""


@dataclass(frozen=True)
class ImageGoal:
    """Target ``index`` is at ``position`` and wanted at ``desired`` [px from the centre]."""

    index: int
    position: FloatArray
    desired: FloatArray
    visible: bool

    @classmethod
    def of(cls, reference: Reference, features: Mapping[str, FloatArray]) -> ImageGoal:
        index = int(reference["target_index"])
        positions = features["targets"]
        if not 0 <= index < len(positions):
            raise ConfigError(f"the task asks for target {index}; the perceiver tracks "
                              f"{len(positions)} (its `targets` parameter)")
        return cls(index, np.asarray(positions[index], dtype=float),
                   np.asarray(reference["desired_position"], dtype=float),
                   bool(features["target_visible"][index]))

    @property
    def error(self) -> FloatArray:
        """desired − position (2,) [px]."""
        return self.desired - self.position


def wanted_motion(error: FloatArray, gain: float, max_motion: float) -> FloatArray:
    """The image motion to ask for in one frame (2,) [px]."""
    step = gain * np.asarray(error, dtype=float)
    length = float(np.hypot(*step))
    return step if length <= max_motion else step * (max_motion / length)


def non_redundant(actuation: FloatArray, high: float, project: bool = True) -> FloatArray:
    """Clip to [0, high], then (with ``project``) subtract the lowest (eq. 15).

    Clipping first drops the part of a move that would take a chamber below zero. The
    other order (raising the other chambers instead, which bends the body the same way)
    follows the models' moves more literally and tracked worse: near a face of the set the
    models' moves carry a spurious deflation of the empty chamber (none of the samples can
    go there), and raising the others turned it into real motion (the ∞ path without
    learning: 7.6 px RMS against 5.4 px, docs/experiments.md)."""
    a = np.clip(np.asarray(actuation, dtype=float), 0.0, high)
    return a - a.min() if project else a


def finite(values: FloatArray) -> bool:
    """Every value finite (a lost match gives NaN)."""
    return bool(np.all(np.isfinite(values)))
