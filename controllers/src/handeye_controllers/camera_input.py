"""Frames worth measuring when the arm moves between looks, and the blob features read.

:class:`FrameAfterRest` picks the frames exposed after the arm came to rest: a controller
that pairs poses with images must not use one exposed during a move. :class:`Seen` reads
the features of a ``blob`` perceiver (``Observation.features[label]``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.types import Frame, JointState

__all__ = ["BLOB_FEATURES", "NOT_SEEN", "FrameAfterRest", "Seen"]

BLOB_FEATURES = ("visible", "centre", "area")
"""The features of a blob perceiver the controllers read."""


@dataclass(frozen=True)
class Seen:
    """The object as a blob perceiver saw it in one frame.

    Attributes
    ----------
    visible : bool
    x, y : float
        Centre from the image centre [px] (0 when not visible).
    area : float
        [px]
    """

    visible: bool
    x: float = 0.0
    y: float = 0.0
    area: float = 0.0

    @classmethod
    def of(cls, features: Mapping[str, FloatArray]) -> Seen:
        """Read the ``visible``, ``centre`` and ``area`` features."""
        if not features["visible"]:
            return NOT_SEEN
        x, y = features["centre"]
        return cls(True, float(x), float(y), float(features["area"]))


NOT_SEEN = Seen(visible=False)



class FrameAfterRest:
    """Picks each new frame exposed after the arm came to rest, and no other.

    A frame exposed while the arm still moved shows the scene from where the arm was then,
    so a controller that pairs poses with images must wait for one exposed after the stop.

    Attributes
    ----------
    rest_since : float
        When the arm came to rest [s]; −inf when it is at rest from the start.
    sequence : int
        The last frame taken.
    """

    def __init__(self) -> None:
        self.rest_since = -math.inf
        self.sequence = -1

    def expect_motion(self) -> None:
        """A move was just sent: take no frame before it has ended."""
        self.rest_since = math.inf

    def take(self, joints: JointState, frame: Frame) -> bool:
        """Is ``frame`` new and exposed while the arm has been at rest?"""
        if np.any(np.abs(joints.dq) > 1e-9):
            self.rest_since = math.inf
            return False
        self.rest_since = min(self.rest_since, joints.t)
        if frame.sequence == self.sequence or frame.t < self.rest_since - 1e-9:
            return False
        self.sequence = frame.sequence
        return True
