"""Two small controllers for tests and the quick-start: proportional joint control, idle."""

from __future__ import annotations

from types import MappingProxyType
from typing import Annotated, Any

import numpy as np

from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError, unobserved
from handeye_hal.signal_families import FAMILIES
from handeye_hal.signals import Signal
from handeye_hal.types import (
    Command,
    CommandMode,
    JointCommand,
    Observation,
    Reference,
    RigDescription,
)
from handeye_hal.units import Unit

__all__ = ["IdleController", "ProportionalJointController"]


class ProportionalJointController(Controller):
    """Follows a joint reference with ``v = dq_ref + gain·(q_ref − q)`` (or position set-points).

    Uses velocity commands when the robot has them, else position set-points; both are
    clipped to the joint limits. With no joint reference it holds the current position.

    Parameters
    ----------
    gain : float
        Proportional gain [1/s].
    """

    requires = frozenset({"robot"})
    needs_reference = MappingProxyType({"q": None, "dq": None})

    def __init__(self, rig: RigDescription, *, gain: Annotated[float, Unit("1/s")] = 5.0
                 ) -> None:
        super().__init__(rig)
        if gain <= 0:
            raise ConfigError(f"must be > 0 1/s, got {gain}", path="gain")
        if not rig.command_modes:
            raise ConfigError("the robot accepts no joint commands; choose a controller for "
                              "its actuators (e.g. pressures)")
        self.gain = gain
        self._error = 0.0

    def reset(self, rng: np.random.Generator) -> None:
        self._error = 0.0

    def step(self, observation: Observation, reference: Reference) -> Command:
        if observation.joints is None:
            raise unobserved("joint state", "robot")
        limits = self.rig.joint_limits
        if limits is None:
            raise ConfigError("the rig describes no joint limits")
        q = observation.joints.q
        q_ref = q if reference.q is None else np.clip(reference.q, limits.lower, limits.upper)
        self._error = float(np.max(np.abs(q_ref - q)))
        if CommandMode.VELOCITY in self.rig.command_modes:
            dq_ref = np.zeros_like(q) if reference.dq is None else reference.dq
            v = np.clip(dq_ref + self.gain * (q_ref - q), -limits.max_velocity,
                        limits.max_velocity)
            return Command(joints=JointCommand(CommandMode.VELOCITY, v))
        return Command(joints=JointCommand(CommandMode.POSITION, q_ref))

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("max_abs_error", "rad", "largest |q_ref − q| over the joints"),)

    def diagnostics(self) -> dict[str, float]:
        return {"max_abs_error": self._error}


class IdleController(Controller):
    """Sends nothing: the rig stays as the task leaves it (for checking tasks alone).

    With ``family`` (a name in :data:`~handeye_hal.signal_families.FAMILIES`) it publishes
    that signal family, for a task that judges it: every member NaN, every flag 0 (it
    never tracks nor estimates anything).
    """

    def __init__(self, rig: RigDescription, *, family: str | None = None) -> None:
        super().__init__(rig)
        if family is not None:
            if family not in FAMILIES:
                raise ConfigError(f"expected one of {sorted(FAMILIES)}, got {family!r}",
                                  path="family")
            self.publishes = (FAMILIES[family],)

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to forget."""

    def step(self, observation: Observation, reference: Reference) -> Command:
        return Command()

    def signals(self) -> tuple[Signal, ...]:
        return tuple(s for family in self.publishes for s in family.members)

    def diagnostics(self) -> dict[str, Any]:
        return {s.name: (0.0 if s.unit == "1" and not s.shape else np.full(s.shape, np.nan))
                for s in self.signals()}
