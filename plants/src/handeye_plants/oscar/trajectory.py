"""The OSCAR controller's trajectory generator (thesis appendix C.3.1).

Every 12.5 ms interrupt each joint moves towards its set-point with a constant
acceleration/deceleration time (``accel_time``: from rest to ``max_velocity`` and back) and
at most ``max_velocity``. A new set-point replaces the old one at once, and the motion
continues from the current position and velocity (interruptible set-points, figure 4.1).
In acceleration mode (:meth:`TrajectoryGenerator.set_acceleration`, thesis chapter 5) the
joints integrate a commanded acceleration instead, within ``max_velocity`` and the range.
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

    def __init__(self, q: FloatArray, max_velocity: FloatArray, accel_time: float, *,
                 lower: FloatArray | None = None, upper: FloatArray | None = None) -> None:
        self.q = np.array(q, dtype=float)
        self.dq = np.zeros_like(self.q)
        self.target = self.q.copy()
        self.max_velocity = np.asarray(max_velocity, dtype=float)
        self.acceleration = self.max_velocity / accel_time
        self.lower = np.full_like(self.q, -np.inf) if lower is None else np.asarray(lower)
        self.upper = np.full_like(self.q, np.inf) if upper is None else np.asarray(upper)
        self.commanded: FloatArray | None = None
        """The acceleration being integrated [rad/s²]; None in position mode."""

    def get_state(self) -> dict[str, FloatArray]:
        """Positions, velocities, set-points and the mode, for a plant's snapshot."""
        mode = np.full(len(self.q) + 1, np.nan) if self.commanded is None \
            else np.r_[1.0, self.commanded]
        return {"q": self.q.copy(), "dq": self.dq.copy(), "target": self.target.copy(),
                "commanded": mode}

    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        self.q, self.dq, self.target = (np.array(state[k], dtype=float)
                                        for k in ("q", "dq", "target"))
        mode = np.asarray(state["commanded"], dtype=float)
        self.commanded = None if np.isnan(mode[0]) else mode[1:].copy()

    def set_target(self, target: FloatArray) -> None:
        """Move to ``target`` [rad] from wherever the joints are now (position mode)."""
        self.target = np.array(target, dtype=float)
        self.commanded = None

    def set_acceleration(self, acceleration: FloatArray) -> None:
        """Integrate ``acceleration`` [rad/s²] from now on (acceleration mode)."""
        self.commanded = np.array(acceleration, dtype=float)

    @property
    def settled(self) -> bool:
        return bool(np.all(self.q == self.target) and np.all(self.dq == 0))

    def tick(self) -> None:
        """One 12.5 ms interrupt (position mode)."""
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

    def integrate(self, dt: float) -> None:
        """The commanded acceleration over ``dt`` [s] exactly (acceleration mode): a joint
        at its speed limit coasts, one at its range's end stops."""
        assert self.commanded is not None
        dq = np.clip(self.dq + self.commanded * dt, -self.max_velocity, self.max_velocity)
        q = self.q + 0.5 * (self.dq + dq) * dt
        stopped = (q < self.lower) | (q > self.upper)
        self.q = np.clip(q, self.lower, self.upper)
        self.dq = np.where(stopped, 0.0, dq)
        self.target = self.q.copy()
