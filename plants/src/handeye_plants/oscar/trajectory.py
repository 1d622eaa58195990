"""The OSCAR controller's trajectory generator (thesis appendix C.3.1).

Every 12.5 ms interrupt each joint moves towards its set-point with a constant
acceleration/deceleration time (``accel_time``: from rest to ``max_velocity`` and back) and
at most ``max_velocity``. A new set-point replaces the old one at once, and the motion
continues from the current position and velocity (interruptible set-points, figure 4.1).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["INTERRUPT", "InterruptClock", "TrajectoryGenerator"]

INTERRUPT = 0.0125
"""Interrupt period of the trajectory controller [s]."""


class InterruptClock:
    """Counts the 12.5 ms interrupts that fall into steps of any length.

    A plant stepped by ``dt`` runs ``advance(dt)`` interrupts and carries the rest of ``dt``
    over to the next step, so its time is exact for any control period.
    """

    def __init__(self) -> None:
        self.ticks, self.remainder = 0, 0.0

    @property
    def time(self) -> float:
        """[s]"""
        return self.ticks * INTERRUPT + self.remainder

    def advance(self, dt: float) -> int:
        """Add ``dt`` [s]; return the number of interrupts now due."""
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        total = self.remainder + dt
        ticks = math.floor(total / INTERRUPT + 1e-9)
        self.ticks += ticks
        self.remainder = total - ticks * INTERRUPT
        return ticks

    def get_state(self) -> FloatArray:
        return np.array([self.ticks, self.remainder])

    def set_state(self, state: FloatArray) -> None:
        self.ticks, self.remainder = int(state[0]), float(state[1])


class TrajectoryGenerator:
    """Joint positions and velocities of ``n`` joints following interruptible set-points.

    Parameters
    ----------
    max_velocity : ndarray, shape (n,)
        [rad/s]
    accel_time : float
        Time to reach ``max_velocity`` from rest [s].
    """

    def __init__(self, q: FloatArray, max_velocity: FloatArray, accel_time: float) -> None:
        self.q = np.array(q, dtype=float)
        self.dq = np.zeros_like(self.q)
        self.target = self.q.copy()
        self.max_velocity = np.asarray(max_velocity, dtype=float)
        self.acceleration = self.max_velocity / accel_time

    def get_state(self) -> dict[str, FloatArray]:
        """Positions, velocities and set-points, for a plant's snapshot."""
        return {"q": self.q.copy(), "dq": self.dq.copy(), "target": self.target.copy()}

    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        self.q, self.dq, self.target = (np.array(state[k], dtype=float)
                                        for k in ("q", "dq", "target"))

    def set_target(self, target: FloatArray) -> None:
        """Move to ``target`` [rad] from wherever the joints are now."""
        self.target = np.array(target, dtype=float)

    @property
    def settled(self) -> bool:
        return bool(np.all(self.q == self.target) and np.all(self.dq == 0))

    def tick(self) -> None:
        """One 12.5 ms interrupt."""
        dt, a = INTERRUPT, self.acceleration
        remaining = self.target - self.q
        direction = np.sign(remaining)
        stopping = self.dq**2 / (2 * a)
        moving_towards = self.dq * direction > 0
        brake = moving_towards & (stopping >= np.abs(remaining) - np.abs(self.dq) * dt)
        dv = np.where(brake, -direction * a * dt, direction * a * dt)
        # moving away from the target (after an interruption): brake first
        dv = np.where(~moving_towards & (self.dq != 0), -np.sign(self.dq) * a * dt, dv)
        dq = np.clip(self.dq + dv, -self.max_velocity, self.max_velocity)
        q = self.q + 0.5 * (self.dq + dq) * dt
        # arrive exactly: within one step's travel at low speed, snap to the target
        arrive = (np.abs(self.target - q) <= a * dt * dt) & (np.abs(dq) <= a * dt)
        self.q = np.where(arrive, self.target, q)
        self.dq = np.where(arrive, 0.0, dq)
