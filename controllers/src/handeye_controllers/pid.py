"""The PID baseline: the servo-drive unit's "position control mode" (thesis 6.1.2, 6.4.1).

Per joint, a PID on the angle error gives a difference pressure ``u = p1 − p2`` about a
constant total pressure ``p1 + p2`` (the joint's stiffness, section 6.1.1):
``p1 = (total + u)/2``, ``p2 = (total − u)/2``. The integral share depends on the joint
velocity as in the OSCAR controller of appendix C.3.1: factor 1 at rest, smaller while the
joint moves, ``w = 1 / (1 + |ω|/ω_i)``, to keep the integrator from driving oscillations
during motion. Anti-windup: the integral is clamped and frozen while the output is
saturated in the direction the error pushes.

Works on any rig whose valves have two channels per joint, ordered (agonist, antagonist)
joint by joint, with the agonist turning the joint positive.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from handeye_controllers.pressure_pairs import PressurePairs
from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError, unobserved
from handeye_hal.signals import Signal
from handeye_hal.types import Command, Observation, Reference, RigDescription
from handeye_hal.units import Pascals, RadiansPerSecond, Seconds

__all__ = ["PIDPressureController"]


class PIDPressureController(Controller):
    """Joint-space PID producing agonist/antagonist pressures about a constant total.

    Parameters
    ----------
    kp : float
        Proportional gain [Pa/rad] (difference pressure per radian of error).
    ki : float
        Integral gain [Pa/(rad·s)].
    kd : float
        Derivative gain [Pa·s/rad].
    total_pressure : float
        p1 + p2 held for every joint [Pa]; at most twice the highest set-point.
    integral_velocity : float
        Joint speed at which the integral share has fallen to one half [rad/s].
    integral_limit : float
        Largest magnitude of the integral term [Pa].
    derivative_filter : float
        Time constant of the first-order filter on the estimated joint velocity [s].
    """

    requires = frozenset({"robot", "valves"})
    needs_reference = MappingProxyType({"q": None, "dq": None})

    def __init__(
        self,
        rig: RigDescription,
        *,
        kp: float = 1.0e6,
        ki: float = 1.5e6,
        kd: float = 4.0e4,
        total_pressure: Pascals = 4.4e5,
        integral_velocity: RadiansPerSecond = 0.2,
        integral_limit: Pascals = 2.0e5,
        derivative_filter: Seconds = 0.04,
    ) -> None:
        super().__init__(rig)
        self.pairs = PressurePairs.for_rig(rig, total_pressure)
        for name, value in (("kp", kp), ("ki", ki), ("kd", kd)):
            if value < 0:
                raise ConfigError(f"must be >= 0, got {value}", path=name)
        for name, value in (("integral_velocity", integral_velocity),
                            ("integral_limit", integral_limit),
                            ("derivative_filter", derivative_filter)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=name)
        self.kp, self.ki, self.kd = kp, ki, kd
        self.total = total_pressure
        self.integral_velocity = integral_velocity
        self.integral_limit = integral_limit
        self.derivative_filter = derivative_filter
        # p1 = (total + u)/2 stays within the pair's range: |u| <= high − low
        self._u_max = self.pairs.high - self.pairs.low
        self._start()

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the integral and the velocity estimate (the PID draws no random numbers)."""
        self._start()

    def _start(self) -> None:
        n = self.rig.n_joints
        self._integral = np.zeros(n)
        self._velocity = np.zeros(n)
        self._previous_q: np.ndarray | None = None
        self._error = np.zeros(n)
        self._saturated = 0.0

    def step(self, observation: Observation, reference: Reference) -> Command:
        if observation.joints is None:
            raise unobserved("joint state", "robot")
        q = observation.joints.q
        dt = self.rig.control_period
        q_ref = q if reference.q is None else reference.q
        dq_ref = np.zeros_like(q) if reference.dq is None else reference.dq
        if self._previous_q is not None:
            raw = (q - self._previous_q) / dt
            alpha = dt / (self.derivative_filter + dt)
            self._velocity += alpha * (raw - self._velocity)
        self._previous_q = q.copy()

        error = q_ref - q
        share = 1.0 / (1.0 + np.abs(self._velocity) / self.integral_velocity)
        candidate = np.clip(self._integral + self.ki * share * error * dt,
                            -self.integral_limit, self.integral_limit)
        u_free = self.kp * error + self.kd * (dq_ref - self._velocity)
        u = u_free + candidate
        # Anti-windup: keep integrating only where the output is not pushed into saturation.
        pushing = (np.abs(u) > self._u_max) & (np.sign(u) == np.sign(error))
        self._integral = np.where(pushing, self._integral, candidate)
        u = np.clip(u_free + self._integral, -self._u_max, self._u_max)
        self._saturated = float(np.mean(pushing))
        self._error = error

        return Command(pressures=self.pairs.split(0.5 * (self.total + u)))

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("max_abs_error", "rad", "largest |θd − θ| over the joints"),
                Signal("integral_max", "Pa", "largest |integral term| over the joints"),
                Signal("saturated_share", "1", "share of joints whose output saturates"))

    def diagnostics(self) -> dict[str, float]:
        return {"max_abs_error": float(np.max(np.abs(self._error))),
                "integral_max": float(np.max(np.abs(self._integral))),
                "saturated_share": self._saturated}
