"""The motion planner of seed 002 (section 2.3): re-targeted at every new prediction.

Velocity and acceleration are bounded by ``v_max = λ·v_ref`` and ``a_max = λ²·a_ref``
(eq. 5): the velocity scaling factor λ stretches the time of every motion by 1/λ. Each
step heads for the target at the highest speed from which it can still stop there,
``√(2·a_max·d)``, and, close to the target, at ``ω·d`` with ``ω = λ·gain_ref``.

Why the linear region: with the stopping law alone, a hand pursuing a target that moves at
speed v settles ``v²/(2·a_max)`` behind it, a lag that grows with the speed, so no single
reaction time fits every train speed (at 0.3 m/s the hand led the waggon by 25 mm, at
0.6 m/s it trailed by 10 mm). Near the target the ``ω·d`` law makes the lag ``v/ω``, i.e. a
constant time 1/ω that the learned reaction time can make up for at any speed. ω scales
with λ like every rate in eq. 4.
"""

from __future__ import annotations

import math

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["BoundedPlanner"]


class BoundedPlanner:
    """A point (2,) moving towards a moving target within speed and acceleration bounds.

    Parameters
    ----------
    position : ndarray, shape (2,)
        Start [m].
    scale : float
        λ [1].
    v_ref, a_ref : float
        Bounds at λ = 1 [m/s, m/s²].
    gain_ref : float
        ω at λ = 1 [1/s]: the approach speed per metre of distance near the target.
    """

    def __init__(self, position: FloatArray, *, scale: float, v_ref: float,
                 a_ref: float, gain_ref: float = 6.0) -> None:
        if scale <= 0 or v_ref <= 0 or a_ref <= 0 or gain_ref <= 0:
            raise ValueError("scale, v_ref, a_ref and gain_ref must be > 0")
        self.position = np.array(position, dtype=float)
        self.velocity = np.zeros(2)
        self.v_max = scale * v_ref
        self.a_max = scale * scale * a_ref
        self.gain = scale * gain_ref

    def step(self, target: FloatArray, dt: float) -> FloatArray:
        """Advance ``dt`` seconds towards ``target`` (2,) [m]; return the new position."""
        offset = np.asarray(target, dtype=float) - self.position
        distance = float(np.linalg.norm(offset))
        if distance > 1e-9:
            speed = min(self.v_max, math.sqrt(2 * self.a_max * distance), self.gain * distance)
            wanted = offset / distance * speed
        else:
            wanted = np.zeros(2)
        change = wanted - self.velocity
        limit = self.a_max * dt
        norm = float(np.linalg.norm(change))
        if norm > limit:
            change *= limit / norm
        self.velocity = self.velocity + change
        self.position = self.position + self.velocity * dt
        return self.position.copy()
