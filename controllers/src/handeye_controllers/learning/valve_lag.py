"""The lag between a pressure set-point and the pressure, learned from the pressure sensor.

A servo valve brings the tube pressure towards its set-point u with a lag: over one control
period ``p[i+1] ≈ α·p[i] + (1 − α)·u[i]`` (a first-order lag of time constant τ gives
α = exp(−Δt/τ); the SoftArm's 40 ms valves at 20 ms give α ≈ 0.61). :class:`ValveLag`
estimates α by least squares with forgetting from the measured pressures and the
set-points sent, and inverts the relation: the set-point that brings the pressure from p
to a wanted p* in one period is ``u = (p* − α·p)/(1 − α)``. Nothing about the valve is
assumed but the form of the relation; a rate limit or quantisation shows as scatter.
"""

from __future__ import annotations

import math

__all__ = ["ValveLag"]


class ValveLag:
    """Least-squares estimate of α in ``p[i+1] − u[i] = α·(p[i] − u[i])``.

    Parameters
    ----------
    memory : float
        Forgetting factor per sample (0.999: about the last 1000 samples count).
    initial : float
        α until the first informative sample.
    largest : float
        α is clipped to [0, largest]: the inverse gains 1/(1 − α), which must stay bounded.
    """

    def __init__(self, memory: float = 0.999, initial: float = 0.5,
                 largest: float = 0.9) -> None:
        if not 0 < memory <= 1 or not 0 <= initial <= largest < 1:
            raise ValueError(f"expected 0 < memory <= 1 and 0 <= initial <= largest < 1, got "
                             f"{memory}, {initial}, {largest}")
        self.memory, self.initial, self.largest = memory, initial, largest
        self._xy = self._xx = 0.0

    @property
    def alpha(self) -> float:
        """The current estimate of α [1]."""
        if self._xx <= 1e-12:
            return self.initial
        return min(max(self._xy / self._xx, 0.0), self.largest)

    @property
    def sums(self) -> tuple[float, float]:
        """The running sums (Σxy, Σx²) of the estimate: what a saved state keeps."""
        return self._xy, self._xx

    def restore(self, xy: float, xx: float) -> None:
        """Continue from saved :attr:`sums`."""
        if not (math.isfinite(xy) and math.isfinite(xx) and xx >= 0):
            raise ValueError(f"expected finite sums with Σx² >= 0, got {xy}, {xx}")
        self._xy, self._xx = float(xy), float(xx)

    def update(self, before: float, setpoint: float, after: float) -> None:
        """Add one period: pressure ``before``, set-point ``setpoint``, pressure ``after``
        (any one unit, e.g. scaled pressure)."""
        x, y = before - setpoint, after - setpoint
        self._xy = self.memory * self._xy + x * y
        self._xx = self.memory * self._xx + x * x

    def setpoint(self, now: float, wanted: float) -> float:
        """The set-point that brings the pressure from ``now`` to ``wanted`` in one period."""
        alpha = self.alpha
        return (wanted - alpha * now) / (1 - alpha)
