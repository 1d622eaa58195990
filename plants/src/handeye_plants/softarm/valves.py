"""Servo-valve dynamics: 11-bit set-points, first-order pressure response with a rate limit.

Within one control period the set-point is constant, so each tube's pressure follows a
closed-form path: a ramp at the rate limit while the first-order response would be faster
than the limit, then the exponential approach. The path is handed to the force law as
parameters (see :class:`ValveSegment`), so the integrator sees the pressure change
continuously inside the period instead of as a step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["ValveSegment"]


@dataclass(frozen=True)
class ValveSegment:
    """The pressure path of every tube over one period from ``p0`` towards ``target``.

    ``p(s) = p0 + rate·s`` for ``s < t_ramp``, then
    ``p(s) = target + (p_ramp − target)·exp(−(s − t_ramp)/tau)``, with s the time since the
    start of the period [s]. All arrays have shape (n_tubes,).
    """

    p0: FloatArray
    target: FloatArray
    rate: FloatArray  # signed ramp rate [Pa/s]
    t_ramp: FloatArray  # [s]
    p_ramp: FloatArray  # pressure when the ramp ends [Pa]
    tau: float

    @classmethod
    def plan(cls, p0: FloatArray, target: FloatArray, tau: float, rate_limit: float
             ) -> ValveSegment:
        """Plan the path from ``p0`` to ``target`` for time constant ``tau`` [s] and the
        largest rate of pressure change ``rate_limit`` [Pa/s]."""
        gap = target - p0
        sign = np.sign(gap)
        # The first-order response starts at |gap|/tau; it is rate-limited until the gap has
        # shrunk to rate_limit·tau.
        t_ramp = np.maximum(0.0, (np.abs(gap) - rate_limit * tau) / rate_limit)
        p_ramp = np.where(t_ramp > 0, target - sign * rate_limit * tau, p0)
        return cls(p0=p0.copy(), target=target.copy(), rate=sign * rate_limit, t_ramp=t_ramp,
                   p_ramp=p_ramp, tau=tau)

    def at(self, s: float) -> FloatArray:
        """Pressures [Pa] at time ``s`` [s] into the period."""
        ramp = self.p0 + self.rate * s
        settle = self.target + (self.p_ramp - self.target) * np.exp(-(s - self.t_ramp)
                                                                    / self.tau)
        return np.where(s < self.t_ramp, ramp, settle)

    def mean(self, duration: float, samples: int = 9) -> FloatArray:
        """Average pressure over ``[0, duration]`` [Pa] (Simpson's rule)."""
        s = np.linspace(0.0, duration, samples)
        values = np.array([self.at(float(x)) for x in s])
        weights = np.ones(samples)
        weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
        return (weights @ values) / weights.sum()
