"""The bright object's centre and area in a frame: threshold, then image moments.

Centre (x, y) in pixels relative to the image centre (x right, y down) and area A in
pixels (thesis 3.1, C.3.2). With no bright pixel the object is not visible; a blob
touching the border of the image (or of the searched window) is not complete, its centre
and area biased.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from handeye_hal.types import Frame

__all__ = ["NOT_VISIBLE", "Blob", "find_blob"]


@dataclass(frozen=True)
class Blob:
    """What the camera sees of the object.

    Attributes
    ----------
    visible : bool
        False when no object pixel was found (the other fields are then 0).
    x, y : float
        Centre relative to the image centre [px], x to the right, y down.
    area : float
        [px]
    complete : bool
        False when the blob touches the image (or window) border.
    """

    visible: bool
    x: float = 0.0
    y: float = 0.0
    area: float = 0.0
    complete: bool = False


NOT_VISIBLE = Blob(visible=False)


def find_blob(frame: Frame, *, threshold: int = 128,
              window: tuple[float, float, int] | None = None,
              channel: int | None = None, grey: bool = False) -> Blob:
    """Find the bright object in ``frame``.

    Parameters
    ----------
    threshold : int
        Grey level separating object from background.
    window : (x, y, half_size), optional
        Search only in the square of ``2·half_size`` px around (x, y) [px, relative to
        the image centre], e.g. around a prediction.
    channel : int, optional
        For colour images: look in this channel only (e.g. 0 for a red light), instead
        of the grey level.
    grey : bool
        Grey-level moments: every pixel around the thresholded blob counts with its
        fraction of object, (I − background)/(object − background) clipped to [0, 1], the
        background being the image's median and the object its brightest level. The
        edge's anti-aliased and blurred pixels then carry sub-pixel information: for a
        30-px disc moving by fractions of a pixel the area's frame-to-frame change falls
        below 0.05 %, under a third of the mask's, which is what a depth measured from the
        change of 1/√A needs (thesis 5.4; docs/perception.md).
    """
    image: np.ndarray
    if frame.image.ndim == 2:
        image = frame.image
    elif channel is not None:
        image = cv2.extractChannel(frame.image, channel)
    else:
        image = cv2.cvtColor(frame.image, cv2.COLOR_RGB2GRAY)
    height, width = image.shape
    left, top = 0, 0
    if window is not None:
        cx, cy, half = window
        left = int(np.clip(round(width / 2 + cx - half), 0, width))
        top = int(np.clip(round(height / 2 + cy - half), 0, height))
        right = int(np.clip(round(width / 2 + cx + half), 0, width))
        bottom = int(np.clip(round(height / 2 + cy + half), 0, height))
        image = image[top:bottom, left:right]
    if image.size == 0:
        return NOT_VISIBLE
    _, mask = cv2.threshold(image, threshold, 255, cv2.THRESH_BINARY)
    # the moments of the bright pixels' bounding box are those of the whole mask, at a
    # fraction of the cost for a small object in a large image
    x0, y0, w, h = cv2.boundingRect(mask)
    if w == 0:
        return NOT_VISIBLE
    rows, cols = mask.shape
    # grey moments also need the blurred rim around the box inside the searched area
    reach = GREY_MARGIN if grey else 0
    border = x0 <= reach or y0 <= reach or x0 + w >= cols - reach or y0 + h >= rows - reach
    if grey:
        m, x0, y0 = _grey_moments(image, mask, x0, y0, w, h)
    else:
        m = cv2.moments(mask[y0:y0 + h, x0:x0 + w], binaryImage=True)
    x = left + x0 + m["m10"] / m["m00"] - width / 2
    y = top + y0 + m["m01"] / m["m00"] - height / 2
    return Blob(visible=True, x=float(x), y=float(y), area=float(m["m00"]), complete=not border)


GREY_MARGIN = 3
"""Pixels around the thresholded box that grey moments include (the blur's reach)."""


def _grey_moments(image: np.ndarray, mask: np.ndarray, x0: int, y0: int, w: int, h: int
                  ) -> tuple[dict[str, float], int, int]:
    """Moments of the object fractions in the box grown by ``GREY_MARGIN`` px, and the
    grown box's corner; the mask's moments when the object fills most of the image (no
    background level to measure against)."""
    rows, cols = image.shape
    left, top = max(x0 - GREY_MARGIN, 0), max(y0 - GREY_MARGIN, 0)
    right, bottom = min(x0 + w + GREY_MARGIN, cols), min(y0 + h + GREY_MARGIN, rows)
    patch = image[top:bottom, left:right].astype(np.float32)
    background = float(np.median(image))
    brightest = float(patch.max())
    if brightest <= background:
        return cv2.moments(mask[y0:y0 + h, x0:x0 + w], binaryImage=True), x0, y0
    fraction = np.clip((patch - background) / (brightest - background), 0.0, 1.0)
    return cv2.moments(fraction), left, top
