"""Clocks: a simulated clock runs as fast as the machine allows; a real-time clock paces.

The real-time clock sleeps to ~150 us before each absolute deadline and spins the rest,
which wakes within a few tens of microseconds (``time.sleep`` alone wakes 40-100 us late,
with multi-millisecond outliers). A tick whose work ends after its deadline is an overrun;
the clock then re-bases its deadlines instead of trying to catch up with a burst.
"""

from __future__ import annotations

import time
from typing import Protocol

__all__ = ["Clock", "RealTimeClock", "SimulatedClock"]


class Clock(Protocol):
    """Paces the loop. ``start`` once, then ``wait`` after each tick's work."""

    period: float
    overruns: int
    realtime: bool

    def start(self) -> None: ...

    def wait(self) -> None: ...


class SimulatedClock:
    """No pacing: simulated time advances only by stepping the plant.

    Parameters
    ----------
    period : float
        Control period [s].
    """

    realtime = False

    def __init__(self, period: float) -> None:
        self.period = period
        self.overruns = 0

    def start(self) -> None:
        pass

    def wait(self) -> None:
        pass


class RealTimeClock:
    """Paces ticks to wall-clock deadlines, sleep-then-spin, counting overruns.

    Parameters
    ----------
    period : float
        Control period [s].
    spin : float
        Time before each deadline spent spinning instead of sleeping [s].
    """

    realtime = True

    def __init__(self, period: float, spin: float = 150e-6) -> None:
        if period <= 0:
            raise ValueError(f"period must be > 0 s, got {period}")
        self.period = period
        self.spin = spin
        self.overruns = 0
        self.worst_lateness = 0.0
        self._deadline = 0.0

    def start(self) -> None:
        self._deadline = time.perf_counter() + self.period

    def wait(self) -> None:
        now = time.perf_counter()
        if now > self._deadline:
            self.overruns += 1
            self.worst_lateness = max(self.worst_lateness, now - self._deadline)
            self._deadline = now + self.period
            return
        remaining = self._deadline - now - self.spin
        if remaining > 0:
            time.sleep(remaining)
        while time.perf_counter() < self._deadline:
            pass
        self._deadline += self.period
