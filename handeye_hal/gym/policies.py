"""Scripted policies for the ``policy`` controller and the Gymnasium examples.

A policy factory takes the rig's :class:`~handeye_hal.gym.convert.ActionLayout` and its
options and returns ``policy(observation) -> action``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from handeye_hal.errors import UsageError
from handeye_hal.gym.convert import ActionLayout

__all__ = ["HoldPolicy", "JointPIDPolicy", "RandomPolicy"]

Policy = Callable[[Mapping[str, np.ndarray]], np.ndarray]


def HoldPolicy(layout: ActionLayout) -> Policy:
    """The middle of every action range, always."""
    middle = (layout.low + layout.high) / 2
    return lambda observation: middle


def RandomPolicy(layout: ActionLayout, seed: int = 0) -> Policy:
    """Uniform actions within the bounds, from its own seeded stream."""
    rng = np.random.default_rng(seed)
    return lambda observation: rng.uniform(layout.low, layout.high)


class JointPIDPolicy:
    """A PID per joint of a pneumatic rig, from ``q`` and ``reference/q`` and ``reference/dq``: the
    difference pressure u = p1 − p2 about a constant ``total_pressure``, a filtered
    velocity estimate and a clamped integral (the thesis's position control mode).

    Parameters
    ----------
    layout : ActionLayout
        Two pressures per joint, (agonist, antagonist).
    kp, ki, kd : float
        [Pa/rad], [Pa/(rad·s)], [Pa·s/rad].
    total_pressure : float
        p1 + p2 [Pa].
    period : float
        Control period [s].
    derivative_filter : float
        Time constant of the velocity estimate's filter [s].
    integral_limit : float
        [Pa]
    """

    def __init__(self, layout: ActionLayout, kp: float = 1.0e6, ki: float = 1.5e6,
                 kd: float = 4.0e4, total_pressure: float = 4.4e5, period: float = 0.02,
                 derivative_filter: float = 0.04, integral_limit: float = 2.0e5) -> None:
        self.layout = layout
        self.kp, self.ki, self.kd, self.total = kp, ki, kd, total_pressure
        self.period, self.filter, self.limit = period, derivative_filter, integral_limit
        self._integral: np.ndarray | None = None
        self._previous: np.ndarray | None = None
        self._velocity: np.ndarray | None = None

    def __call__(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        q = np.asarray(observation["q"], dtype=float)
        wanted = np.asarray(observation.get("reference/q", q), dtype=float)
        wanted_velocity = np.asarray(observation.get("reference/dq", np.zeros_like(q)))
        if self._integral is None:
            self._integral, self._velocity = np.zeros_like(q), np.zeros_like(q)
        if self._velocity is None:
            raise UsageError("JointPIDPolicy: no velocity yet: call reset() before step()")
        if self._previous is not None:
            alpha = self.period / (self.filter + self.period)
            self._velocity += alpha * ((q - self._previous) / self.period - self._velocity)
        self._previous = q.copy()
        error = wanted - q
        self._integral = np.clip(self._integral + self.ki * error * self.period,
                                 -self.limit, self.limit)
        u = self.kp * error + self.kd * (wanted_velocity - self._velocity) + self._integral
        pairs = np.column_stack([(self.total + u) / 2, (self.total - u) / 2]).reshape(-1)
        return np.clip(pairs, self.layout.low, self.layout.high)
