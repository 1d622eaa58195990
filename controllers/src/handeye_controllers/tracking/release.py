"""When to drop an object into the moving waggon (seed 002, section 4).

The magnet lets go when the hand and the waggon matched within ``tolerance`` in ``frames``
consecutive images while the waggon's filtered acceleration was below
``max_acceleration`` ("this guarantees a correct prediction of the target's position"),
and where the object will land — it keeps the hand's velocity for ``fall_time`` — is
within ``tolerance`` of where the waggon will be then. ``reload_time`` after a release the
magnet holds the next object.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["ReleaseRule"]


class ReleaseRule:
    """The magnet's state from the hand–waggon match.

    Parameters
    ----------
    tolerance : float
        Largest hand–waggon distance that counts as matched, now and at landing [m].
    frames : int
        Consecutive matched images before a release.
    max_acceleration : float
        Largest filtered waggon acceleration in a matched image [m/s²].
    reload_time : float
        Time from a release to holding the next object [s].
    fall_time : float
        Time a released object takes to land [s].
    """

    def __init__(self, *, tolerance: float, frames: int, max_acceleration: float,
                 reload_time: float, fall_time: float) -> None:
        if tolerance <= 0 or frames < 1 or max_acceleration <= 0 or reload_time < 0 \
                or fall_time < 0:
            raise ValueError("expected tolerance > 0 m, frames >= 1, max_acceleration > 0 "
                             f"m/s², reload_time >= 0 s and fall_time >= 0 s, got {tolerance}, "
                             f"{frames}, {max_acceleration}, {reload_time}, {fall_time}")
        self.tolerance, self.frames = tolerance, frames
        self.max_acceleration, self.reload_time = max_acceleration, reload_time
        self.fall_time = fall_time
        self.matched = 0  # consecutive matched images
        self.releases = 0
        self.landing_error = float("nan")  # at the last check [m]
        self._released_at: float | None = None

    def count(self, error: float, acceleration: float, visible: bool) -> None:
        """After a new image: the hand's distance from the waggon now [m] and its filtered
        acceleration [m/s²]."""
        calm = acceleration < self.max_acceleration
        self.matched = self.matched + 1 if visible and calm and error < self.tolerance else 0

    def magnet(self, t: float, hand: FloatArray, hand_velocity: FloatArray,
               waggon_at: Callable[[float], FloatArray]) -> bool:
        """Should the magnet hold at time ``t`` [s]?

        ``hand`` (2,) [m] and ``hand_velocity`` (2,) [m/s] now; ``waggon_at(dt)`` the
        waggon's predicted position (2,) [m] ``dt`` seconds from now.
        """
        if self._released_at is not None:
            if t - self._released_at < self.reload_time:
                return False
            self._released_at = None
            self.matched = 0
        if self.matched >= self.frames:
            landing = hand + hand_velocity * self.fall_time
            self.landing_error = float(np.linalg.norm(landing - waggon_at(self.fall_time)))
            if self.landing_error < self.tolerance:
                self._released_at = t
                self.releases += 1
                return False
        return True
