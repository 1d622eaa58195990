"""Template matching by normalised cross-correlation, with a sub-pixel peak (seed 003, eq. 6-7).

``cv2.matchTemplate`` scores every placement of a template in a search region and
``cv2.minMaxLoc`` finds the best (eq. 7). The paper uses ``TM_CCORR_NORMED`` (eq. 6: no
mean subtracted); ``TM_CCOEFF_NORMED`` (zero-mean) is offered beside it, being less
fooled by brightness changes. A parabola through the peak and its neighbours, per axis,
refines the peak to a fraction of a pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["METHODS", "Match", "match"]

METHODS = {"ccorr_normed": cv2.TM_CCORR_NORMED, "ccoeff_normed": cv2.TM_CCOEFF_NORMED}


@dataclass(frozen=True)
class Match:
    """Where a template's top-left corner fits best [px, image coordinates] and how well
    (the correlation at the peak)."""

    x: float
    y: float
    score: float


def _vertex(left: float, centre: float, right: float) -> float:
    """Offset of a parabola's vertex through three equally spaced values, in [-0.5, 0.5]."""
    curvature = left - 2.0 * centre + right
    if curvature >= 0.0:  # not a peak (flat or a valley): no refinement
        return 0.0
    return float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))


def match(image: np.ndarray, template: np.ndarray, region: tuple[int, int, int, int],
          *, method: str = "ccorr_normed", subpixel: bool = True) -> Match | None:
    """Find ``template`` in ``image[y0:y1, x0:x1]`` (``region = (x0, y0, x1, y1)``, clipped
    to the image); None when the region cannot hold the template."""
    height, width = image.shape[:2]
    th, tw = template.shape[:2]
    x0, y0 = max(0, region[0]), max(0, region[1])
    x1, y1 = min(width, region[2]), min(height, region[3])
    if x1 - x0 < tw or y1 - y0 < th:
        return None
    scores = cv2.matchTemplate(image[y0:y1, x0:x1], template, METHODS[method])
    _, best, _, (px, py) = cv2.minMaxLoc(scores)
    dx = dy = 0.0
    if subpixel:
        if 0 < px < scores.shape[1] - 1:
            dx = _vertex(*(float(v) for v in scores[py, px - 1:px + 2]))
        if 0 < py < scores.shape[0] - 1:
            dy = _vertex(*(float(v) for v in scores[py - 1:py + 2, px]))
    return Match(x=x0 + px + dx, y=y0 + py + dy, score=float(best))
