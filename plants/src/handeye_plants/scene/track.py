"""The model train's closed track and its speed profile.

The track is an exact straight stretch along the bottom of the 3 × 2 m workspace, where
learning passes are made, closed by an irregular quintic spline through control points
that leaves and rejoins the straight tangentially and with zero curvature. The speed along
it is the configured top speed, lowered where the curvature would exceed the normal
acceleration limit (``v ≤ √(a_n / κ)``) and blended with a tangential acceleration limit.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import make_interp_spline

from handeye_hal.arrays import FloatArray

__all__ = ["CURVE_POINTS", "STRAIGHT", "Track"]

STRAIGHT = np.array([[0.5, 0.3], [2.5, 0.3]])
"""Start and end of the straight [m]; the train runs along it in +x."""
CURVE_POINTS = np.array([
    [2.8, 0.7], [2.7, 1.4], [2.3, 1.75], [1.9, 1.35], [1.45, 1.7], [0.9, 1.65],
    [0.35, 1.35], [0.2, 0.75],
])
"""Where the rest of the loop passes [m] (assumed: an irregular loop filling the workspace)."""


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
    spacing : float
        Distance between the stored samples of the track [m].

    Attributes
    ----------
    arc, speed, curvature : ndarray, shape (N,)
        Arc length [m], speed [m/s] and curvature [1/m] at the samples; ``arc[0] = 0`` is
        the start of the straight.
    straight : (float, float)
        Arc lengths of the straight's start and end [m].
    """

    def __init__(self, speed: float, normal_acceleration: float,
                 tangential_acceleration: float = 0.5, spacing: float = 0.002) -> None:
        self.top_speed = speed
        start, end = STRAIGHT
        line = np.linalg.norm(end - start)
        tangent = (end - start) / line
        straight = start + np.outer(np.arange(0.0, line, spacing), tangent)
        # the curve: a quintic spline on the chord length that leaves and rejoins the line
        # with its direction and zero curvature, so the normal acceleration never jumps
        # (a cubic can only match the direction; the waggon then swerved at once)
        knots = np.vstack([end, CURVE_POINTS, start])
        u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])
        joint = [(1, tangent), (2, np.zeros(2))]
        curve = make_interp_spline(u, knots, k=5, bc_type=(joint, joint))
        fine = np.linspace(0.0, u[-1], int(u[-1] / spacing * 2) + 1)
        d1, d2 = curve(fine, nu=1), curve(fine, nu=2)
        bend = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.linalg.norm(d1, axis=1) ** 3
        self._xy = np.vstack([straight, curve(fine)])
        steps = np.linalg.norm(np.diff(self._xy, axis=0), axis=1)
        self.arc = np.concatenate([[0.0], np.cumsum(steps)])
        self.length = float(self.arc[-1])
        self.straight = (0.0, float(line))
        self.curvature = np.concatenate([np.zeros(len(straight)), np.abs(bend)])
        heading = np.arctan2(*np.gradient(self._xy, axis=0)[:, ::-1].T)
        self._heading = np.unwrap(heading)
        v = np.minimum(speed, np.sqrt(normal_acceleration / np.maximum(self.curvature, 1e-9)))
        a_t = tangential_acceleration
        for _ in range(2):  # forward and backward passes: the tangential limit, around the loop
            for i in range(1, len(v)):
                v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2 * a_t * steps[i - 1]))
            for i in range(len(v) - 2, -1, -1):
                v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * a_t * steps[i]))
        self.speed = v

    def position(self, s: float) -> FloatArray:
        """Position (2,) [m] at arc length ``s`` [m]."""
        s = s % self.length
        return np.array([np.interp(s, self.arc, self._xy[:, 0]),
                         np.interp(s, self.arc, self._xy[:, 1])])

    def heading(self, s: float) -> float:
        """Direction of travel [rad] at ``s``, in [−π, π]."""
        return math.remainder(float(np.interp(s % self.length, self.arc, self._heading)),
                              2 * math.pi)

    def speed_at(self, s: float) -> float:
        """[m/s]"""
        return float(np.interp(s % self.length, self.arc, self.speed))

    def advance(self, s: float, dt: float, substeps: int = 4) -> float:
        """Arc length after driving ``dt`` seconds from ``s`` (midpoint rule)."""
        h = dt / substeps
        for _ in range(substeps):
            s += h * self.speed_at(s + 0.5 * h * self.speed_at(s))
        return s
