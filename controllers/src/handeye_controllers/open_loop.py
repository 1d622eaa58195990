"""Open-loop pressure control: send the task's pressure programme unchanged.

The SoftArm's "pressure control mode" (thesis 6.1.2): the host's pressures go straight to
the valves. Tasks that drive valves open loop put the set-points [Pa], shape
(n_channels,), in ``Reference.target``.
"""

from __future__ import annotations

import numpy as np

from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError
from handeye_hal.types import Command, Observation, Reference, RigDescription

__all__ = ["OpenLoopPressureController"]


class OpenLoopPressureController(Controller):
    """Forwards ``reference.target`` as pressure set-points; holds the last ones without it."""

    requires = frozenset({"valves"})

    def __init__(self, rig: RigDescription) -> None:
        super().__init__(rig)
        self._last: np.ndarray | None = None

    def reset(self, rng: np.random.Generator) -> None:
        self._last = None

    def step(self, observation: Observation, reference: Reference) -> Command:
        target = reference.target
        if target is None:
            return Command() if self._last is None else Command(pressures=self._last)
        if target.shape != (self.rig.n_channels,):
            raise ConfigError(f"the task's pressure programme has shape {target.shape}, "
                              f"expected ({self.rig.n_channels},) for channels "
                              f"{', '.join(self.rig.valve_channels)}")
        self._last = target
        return Command(pressures=target)
