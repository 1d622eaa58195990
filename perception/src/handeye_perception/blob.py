"""The ``blob`` perceiver: the bright object's centre and area in every frame.

The features come from :func:`~handeye_perception.moments.find_blob` (threshold and
image moments, thesis 3.1, C.3.2). The perceiver can attend (seed 002, section 2.4):
given where the controller expects the object, it looks there first, in a square window
(``search = "square"``) or in the paper's Gaussian table of pixels (``"gaussian"``,
:class:`~handeye_perception.window.GaussianWindow`), and in the whole frame when the
object is not there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perceiver
from handeye_hal.signals import Signal
from handeye_hal.types import Attention, CameraIntrinsics, Frame
from handeye_perception.moments import NOT_VISIBLE, Blob, find_blob
from handeye_perception.window import GaussianWindow

__all__ = ["BlobPerceiver"]


class BlobPerceiver(Perceiver):
    """The ``blob`` perceiver: centre and area of the bright object in every frame.

    Features: ``visible`` (1 or 0), ``centre`` (x, y) [px from the image centre; NaN when
    not visible], ``area`` [px], ``complete`` (1: the blob does not touch the border),
    ``pixels_examined`` (the search's cost) and ``window_sigma`` [px] (the Gaussian
    table's spread; NaN until it is built).

    Parameters
    ----------
    threshold : int
        Grey level (0-255) separating object from background.
    channel : int or None
        For colour cameras: look in this channel (0 red, 1 green, 2 blue) instead of the
        grey level.
    search : "whole", "square" or "gaussian"
        Where to look when a controller attends to the object: always the whole frame; a
        square of half size ``window`` around the expected position; or the Gaussian
        table, shaped after ``window_frames`` frames of the square window. Whenever the
        object is not found there, the whole frame is searched.
    window : int
        Half size of the square window [px].
    window_frames : int
        Frames whose prediction errors (found − expected) set the Gaussian table's spread.
    window_draws : int
        Pixel offsets drawn for the Gaussian table.
    moments : "binary" or "grey"
        Moments of the thresholded mask, or grey-level moments with sub-pixel edges
        (:func:`~handeye_perception.moments.find_blob`'s ``grey``; for measuring depth
        from the area's change, e.g. the time-to-contact controller).
    """

    attends = True

    def __init__(self, *, threshold: int = 128, channel: int | None = None,
                 search: Literal["whole", "square", "gaussian"] = "whole", window: int = 40,
                 window_frames: int = 50, window_draws: int = 600,
                 moments: Literal["binary", "grey"] = "binary") -> None:
        if not 0 <= threshold < 255:
            raise ConfigError(f"must be in [0, 255), got {threshold}", path="threshold")
        if channel is not None and channel not in (0, 1, 2):
            raise ConfigError(f"must be 0, 1 or 2, got {channel}", path="channel")
        for key, value, low in (("window", window, 1), ("window_frames", window_frames, 2),
                                ("window_draws", window_draws, 1)):
            if value < low:
                raise ConfigError(f"must be >= {low}, got {value}", path=key)
        if moments not in ("binary", "grey"):
            raise ConfigError(f"expected 'binary' or 'grey', got {moments!r}", path="moments")
        self.threshold, self.channel, self.search = threshold, channel, search
        self.grey = moments == "grey"
        self.window, self.window_frames, self.window_draws = window, window_frames, window_draws

    def reset(self, camera: CameraIntrinsics, rng: np.random.Generator) -> None:
        super().reset(camera, rng)
        self._gaussian: GaussianWindow | None = None
        self._surprises: list[tuple[float, float]] = []  # found − expected [px]
        self._areas: list[float] = []

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("visible", "1", "1 when the object was found, else 0"),
                Signal("centre", "px", "object centre from the image centre, x right, y "
                       "down (NaN: not visible)", (2,), ("x", "y")),
                Signal("area", "px^2", "object area (0: not visible)"),
                Signal("complete", "1", "1 when the blob does not touch the searched border"),
                Signal("pixels_examined", "1", "pixels the search looked at in this frame"),
                Signal("window_sigma", "px", "spread of the Gaussian search table (NaN: "
                       "not built yet)"))

    def _perceive(self, frame: Frame, attention: Attention | None) -> Mapping[str, Any]:
        blob, examined = self._search(frame, attention)
        return {"visible": float(blob.visible),
                "centre": [blob.x, blob.y] if blob.visible else [math.nan, math.nan],
                "area": blob.area, "complete": float(blob.complete),
                "pixels_examined": float(examined),
                "window_sigma": self._gaussian.sigma if self._gaussian else math.nan}

    def _search(self, frame: Frame, attention: Attention | None) -> tuple[Blob, int]:
        whole = frame.image.shape[0] * frame.image.shape[1]
        blob, examined = NOT_VISIBLE, 0
        expected = None if attention is None or self.search == "whole" else attention.centre
        if expected is not None and self._gaussian is not None:
            blob = self._gaussian.find(frame, expected, threshold=self.threshold,
                                       channel=self.channel)
            examined = self._gaussian.pixels
        elif expected is not None:
            blob = find_blob(frame, threshold=self.threshold, channel=self.channel,
                             window=(float(expected[0]), float(expected[1]), self.window),
                             grey=self.grey)
            examined = (2 * self.window) ** 2
        if not blob.visible:  # lost, or nothing expected: the whole frame
            blob = find_blob(frame, threshold=self.threshold, channel=self.channel,
                             grey=self.grey)
            examined += whole
        if self.search == "gaussian" and self._gaussian is None and blob.visible and \
                expected is not None:
            self._learn_spread(blob, expected)
        return blob, examined

    def _learn_spread(self, blob: Blob, expected: np.ndarray) -> None:
        """After ``window_frames`` frames: the table's spread is that of the prediction
        errors, widened by the light's own size (seed 002, figure 5)."""
        self._surprises.append((blob.x - float(expected[0]), blob.y - float(expected[1])))
        self._areas.append(blob.area)
        if len(self._surprises) >= self.window_frames:
            spread = float(np.mean(np.square(self._surprises)))  # per axis [px²]
            sigma = math.sqrt(spread + float(np.mean(self._areas)) / math.pi)
            self._gaussian = GaussianWindow(sigma, self.window_draws, self.rng)
