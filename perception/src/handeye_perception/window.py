"""The Gaussian search window of seed 002 (section 2.4).

Only a table of pixels around the expected image position is examined: offsets drawn once
from a Gaussian whose standard deviation is that of the measured positions around the
expected ones (figure 5), so the pixels are dense where the target usually is. A bright
examined pixel counts with the inverse of its chance of being in the table
(Horvitz–Thompson weights), so the centre and area found are not pulled towards the
expected position, where the table is densest.
"""

from __future__ import annotations

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.types import Frame
from handeye_perception.moments import NOT_VISIBLE, Blob

__all__ = ["GaussianWindow"]

GREY = np.array([0.299, 0.587, 0.114])
"""RGB weights of the grey level (as OpenCV's RGB2GRAY)."""


class GaussianWindow:
    """A fixed table of pixel offsets around an expected position.

    Parameters
    ----------
    sigma : float
        Standard deviation of the offsets [px].
    draws : int
        Offsets drawn; repeated ones are kept once, so the table is a little smaller.
    rng : numpy.random.Generator
    """

    def __init__(self, sigma: float, draws: int, rng: np.random.Generator) -> None:
        if sigma <= 0 or draws < 1:
            raise ValueError(f"expected sigma > 0 px and draws >= 1, got {sigma}, {draws}")
        self.sigma = sigma
        offsets = np.rint(rng.normal(0.0, sigma, (draws, 2))).astype(int)
        self.offsets = np.unique(offsets, axis=0)  # (M, 2): column, row offsets [px]
        # chance that a pixel is in the table: 1 − (1 − q)^draws, q its Gaussian mass
        q = np.exp(-np.sum(self.offsets**2, axis=1) / (2 * sigma * sigma)) / (
            2 * np.pi * sigma * sigma)
        self.weights = 1.0 / -np.expm1(draws * np.log1p(-np.minimum(q, 1 - 1e-12)))

    @property
    def pixels(self) -> int:
        """Pixels examined per image."""
        return len(self.offsets)

    def find(self, frame: Frame, expected: FloatArray, *, threshold: int = 128,
             channel: int | None = None) -> Blob:
        """The bright object among the table's pixels around ``expected`` (2,).

        ``expected`` and the result are relative to the image centre [px], as with
        :func:`~handeye_perception.moments.find_blob`. ``complete`` is False when part of
        the table fell outside the image.
        """
        image = frame.image
        height, width = image.shape[:2]
        cols = np.rint(width / 2 + expected[0]).astype(int) + self.offsets[:, 0]
        rows = np.rint(height / 2 + expected[1]).astype(int) + self.offsets[:, 1]
        inside = (cols >= 0) & (cols < width) & (rows >= 0) & (rows < height)
        values = image[rows[inside], cols[inside]].astype(float)
        if values.ndim == 2:  # colour: one channel, or the grey level as find_blob takes it
            values = values[:, channel] if channel is not None else values @ GREY
        bright = np.zeros(len(cols), dtype=bool)
        bright[inside] = values > threshold
        if not bright.any():
            return NOT_VISIBLE
        w = self.weights[bright]
        area = float(np.sum(w))
        x = float(np.sum(w * cols[bright]) / area) - width / 2
        y = float(np.sum(w * rows[bright]) / area) - height / 2
        return Blob(visible=True, x=x, y=y, area=area, complete=bool(inside.all()))
