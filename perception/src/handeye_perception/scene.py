"""The ``scene`` perceiver: the object's features as a feature-sensing camera measured them.

Simmel, the thesis's simulator (appendix E), handed the controller the object's position
and area as the hand-held camera saw them, without pixels. A camera that senses features
(OSCAR's ``sensor = "features"``) puts its measurements on each frame
(:attr:`handeye_hal.types.Frame.features`); this perceiver reads them instead of the image,
so any controller that reads a blob (``visible``, ``centre``, ``area``, ``complete``) works
unchanged under that condition. It declares what it reads (``reads = "scene"``), and a frame
without features is refused in one line: it never falls back to the pixels silently.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perceiver
from handeye_hal.signals import Signal
from handeye_hal.types import Attention, Frame

__all__ = ["ScenePerceiver"]

FEATURES = ("visible", "centre", "area", "complete")


class ScenePerceiver(Perceiver):
    """The ``scene`` perceiver: ``visible`` (1 or 0), ``centre`` (x, y) [px from the image
    centre], ``area`` [px^2] and ``complete`` (1: measured whole), from the camera's own
    measurements on each frame."""

    reads = "scene"
    """What this perceiver measures: the scene as the camera sensed it, not the frame."""

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("visible", "1", "1 when the camera sensed the object, else 0"),
                Signal("centre", "px", "the object's projected centre from the image centre, "
                       "x right, y down (NaN: not visible)", (2,), ("x", "y")),
                Signal("area", "px^2", "the object's projected area (0: not visible)"),
                Signal("complete", "1", "1 when the object was measured whole"))

    def _perceive(self, frame: Frame, attention: Attention | None) -> Mapping[str, Any]:
        missing = [k for k in FEATURES if k not in frame.features]
        if missing:
            raise ConfigError(
                f"perceiver scene reads the camera's sensed features, but frame "
                f"{frame.sequence} has no {', '.join(missing)}: give the plant a feature "
                "sensor (OSCAR: sensor = 'features') or measure the pixels (perceiver blob)")
        return {k: np.asarray(frame.features[k], dtype=float) for k in FEATURES}
