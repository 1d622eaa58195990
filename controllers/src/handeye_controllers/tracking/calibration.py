"""Hand-eye calibration by a table of grid points (seed 002, section 3.1).

A lamp on the end effector visits the nodes of a regular grid; at each node its image
position and its workspace position are recorded. Any image point is then mapped by
linear interpolation between its neighbouring nodes (here: on the Delaunay triangles of
the image points, scipy's ``LinearNDInterpolator``). The single affine map fitted to the
same table is kept as the baseline the paper rejected.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator

from handeye_hal.arrays import FloatArray

__all__ = ["CalibrationTable", "grid_nodes"]


def grid_nodes(columns: int, rows: int, low: FloatArray, high: FloatArray) -> FloatArray:
    """The ``columns × rows`` nodes (N, 2) [m] of a regular grid over [low, high]."""
    xs = np.linspace(low[0], high[0], columns)
    ys = np.linspace(low[1], high[1], rows)
    return np.array([[x, y] for y in ys for x in xs])


class CalibrationTable:
    """Image → workspace by interpolation in a table of (pixel, position) pairs.

    Parameters
    ----------
    pixels : ndarray, shape (N, 2)
        Image positions of the lamp [px].
    positions : ndarray, shape (N, 2)
        Workspace positions of the lamp [m].
    """

    def __init__(self, pixels: FloatArray, positions: FloatArray) -> None:
        pixels = np.asarray(pixels, dtype=float)
        positions = np.asarray(positions, dtype=float)
        if pixels.shape != positions.shape or pixels.shape[0] < 3:
            raise ValueError(f"expected matching (N, 2) tables with N >= 3, got "
                             f"{pixels.shape} and {positions.shape}")
        self._inside = LinearNDInterpolator(pixels, positions)
        self._outside = NearestNDInterpolator(pixels, positions)
        self._back = LinearNDInterpolator(positions, pixels)
        self._back_outside = NearestNDInterpolator(positions, pixels)
        design = np.column_stack([pixels, np.ones(len(pixels))])
        self._affine, *_ = np.linalg.lstsq(design, positions, rcond=None)

    def to_workspace(self, pixel: FloatArray) -> FloatArray:
        """Workspace position (2,) [m] of an image point (2,) [px] (nearest node outside)."""
        value = self._inside(np.atleast_2d(pixel))[0]
        if np.any(np.isnan(value)):
            value = self._outside(np.atleast_2d(pixel))[0]
        return np.asarray(value, dtype=float)

    def to_image(self, position: FloatArray) -> FloatArray:
        """Image point (2,) [px] of a workspace position (2,) [m]: the same table read the
        other way (nearest node outside it)."""
        value = self._back(np.atleast_2d(position))[0]
        if np.any(np.isnan(value)):
            value = self._back_outside(np.atleast_2d(position))[0]
        return np.asarray(value, dtype=float)

    def linear(self, pixel: FloatArray) -> FloatArray:
        """The single affine map's position (2,) [m] (the baseline)."""
        return np.asarray(np.r_[np.asarray(pixel, dtype=float), 1.0] @ self._affine,
                          dtype=float)
