"""The model train's closed track and its speed profile.

The track is a periodic cubic spline through control points in the 3 × 2 m workspace,
with a straight stretch along the bottom for learning passes. The speed along it is the
configured top speed, lowered where the curvature would exceed the normal acceleration
limit (``v ≤ √(a_n / κ)``) and blended with a tangential acceleration limit.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from handeye_hal.arrays import FloatArray

__all__ = ["CONTROL_POINTS", "Track"]

CONTROL_POINTS = np.array([
    [0.5, 0.3], [1.0, 0.3], [1.5, 0.3], [2.0, 0.3], [2.5, 0.3],  # the straight
    [2.8, 0.7], [2.7, 1.4], [2.3, 1.75], [1.9, 1.35], [1.45, 1.7], [0.9, 1.65],
    [0.35, 1.35], [0.2, 0.75],
])
"""Where the track passes [m] (assumed: an irregular loop filling the workspace)."""


class Track:
    """Arc-length parametrised closed track with a speed profile.

    Parameters
    ----------
    speed : float
        Top speed [m/s].
    normal_acceleration : float
        Largest normal (centripetal) acceleration [m/s²].
    tangential_acceleration : float
        Largest change of speed along the track [m/s²].
    """

    def __init__(self, speed: float, normal_acceleration: float,
                 tangential_acceleration: float = 0.5, samples: int = 4000) -> None:
        self.top_speed = speed
        points = np.vstack([CONTROL_POINTS, CONTROL_POINTS[:1]])
        u = np.arange(len(points), dtype=float)
        self._spline = CubicSpline(u, points, bc_type="periodic")
        fine = np.linspace(0, u[-1], samples + 1)
        xy = self._spline(fine)
        steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        self.arc = np.concatenate([[0.0], np.cumsum(steps)])
        self.length = float(self.arc[-1])
        self._u = fine
        d1, d2 = self._spline(fine, 1), self._spline(fine, 2)
        curvature = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.linalg.norm(
            d1, axis=1) ** 3
        v = np.minimum(speed, np.sqrt(normal_acceleration / np.maximum(curvature, 1e-9)))
        ds = np.diff(self.arc)
        for _ in range(2):  # forward and backward passes: the tangential limit, around the loop
            for i in range(1, len(v)):
                v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2 * tangential_acceleration * ds[i - 1]))
            for i in range(len(v) - 2, -1, -1):
                v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * tangential_acceleration * ds[i]))
        self.speed = v
        self.curvature = curvature

    def _param(self, s: float) -> float:
        return float(np.interp(s % self.length, self.arc, self._u))

    def position(self, s: float) -> FloatArray:
        """Position (2,) [m] at arc length ``s`` [m]."""
        return np.asarray(self._spline(self._param(s)), dtype=float)

    def heading(self, s: float) -> float:
        """Direction of travel [rad] at ``s``."""
        d = self._spline(self._param(s), 1)
        return float(np.arctan2(d[1], d[0]))

    def speed_at(self, s: float) -> float:
        """[m/s]"""
        return float(np.interp(s % self.length, self.arc, self.speed))

    def advance(self, s: float, dt: float, substeps: int = 4) -> float:
        """Arc length after driving ``dt`` seconds from ``s`` (midpoint rule)."""
        h = dt / substeps
        for _ in range(substeps):
            s += h * self.speed_at(s + 0.5 * h * self.speed_at(s))
        return s
