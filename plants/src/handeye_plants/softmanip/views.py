"""Pictures and areas for the soft manipulator's tasks: camera contact sheets, workspaces."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from handeye_hal.arrays import FloatArray
from handeye_hal.plotting import save_figure

__all__ = ["contact_sheet", "hull_area"]


def hull_area(points: FloatArray) -> float:
    """Area of the convex hull of 2-D points (N, 2) [their unit²]; 0 for fewer than 3
    finite points."""
    finite = points[np.all(np.isfinite(points), axis=1)]
    if len(finite) < 3:
        return 0.0
    scale = float(np.max(np.abs(finite))) or 1.0  # cv2 wants float32: keep precision
    hull = cv2.convexHull((finite / scale).astype(np.float32))
    return float(cv2.contourArea(hull)) * scale**2


def contact_sheet(path: Path, views: Sequence[tuple[float, np.ndarray]],
                  marks: Sequence[Sequence[tuple[float, float]]] | None = None) -> Path:
    """Frames side by side, each titled with its time; ``marks`` (per frame, points in px
    from the image centre) are drawn as circles."""
    columns = min(3, len(views))
    rows = -(-len(views) // columns)
    fig = Figure(figsize=(3.2 * columns, 3.4 * rows))
    axes = fig.subplots(rows, columns, squeeze=False)
    for k, ax in enumerate(axes.flat):
        ax.set_axis_off()
        if k >= len(views):
            continue
        t, image = views[k]
        ax.imshow(image, cmap="gray" if image.ndim == 2 else None)
        ax.set_title(f"t = {t:.1f} s", fontsize="small")
        for x, y in (marks[k] if marks else ()):
            ax.add_patch(Circle((x + image.shape[1] / 2, y + image.shape[0] / 2), 10,
                                fill=False, color="lime", linewidth=1.5))
    return save_figure(fig, path)

