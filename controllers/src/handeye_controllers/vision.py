"""The vision pipeline: the white object's centre and area in any camera's frame.

Threshold, then image moments (``cv2.moments``): centre (x, y) in pixels relative to the
image centre (x right, y down) and area A in pixels (thesis 3.1, C.3.2). A window around
a predicted position limits the search (and the cost); with no white pixel, or a blob
touching the border of the image, the object is reported not (fully) visible.
:class:`FrameAfterRest` picks the frames worth measuring when the arm moves between looks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from handeye_hal.types import Frame, JointState

__all__ = ["Blob", "FrameAfterRest", "find_blob"]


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
        False when the blob touches the image (or window) border: centre and area are
        then biased.
    """

    visible: bool
    x: float = 0.0
    y: float = 0.0
    area: float = 0.0
    complete: bool = False


NOT_VISIBLE = Blob(visible=False)


def find_blob(frame: Frame, *, threshold: int = 128,
              window: tuple[float, float, int] | None = None,
              channel: int | None = None) -> Blob:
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
    """
    image: np.ndarray
    if frame.image.ndim == 2:
        image = frame.image
    elif channel is not None:
        image = np.ascontiguousarray(frame.image[:, :, channel])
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
    m = cv2.moments(mask, binaryImage=True)
    if m["m00"] == 0:
        return NOT_VISIBLE
    x = left + m["m10"] / m["m00"] - width / 2
    y = top + m["m01"] / m["m00"] - height / 2
    border = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    return Blob(visible=True, x=float(x), y=float(y), area=float(m["m00"]), complete=not border)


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
