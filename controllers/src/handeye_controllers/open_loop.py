"""Open-loop pressure control: send the task's pressure programme unchanged.

The SoftArm's "pressure control mode" (thesis 6.1.2): the host's pressures go straight to
the valves. Tasks that drive valves open loop give the set-points in the reference field
``pressures`` [Pa], shape (n_channels,).
"""

from __future__ import annotations

import numpy as np

from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError
from handeye_hal.types import Command, Observation, Reference

__all__ = ["OpenLoopPressureController"]


class OpenLoopPressureController(Controller):
    """Forwards the reference field ``pressures`` as pressure set-points."""

    requires = frozenset({"valves"})
    needs_reference = {"pressures": "Pa"}  # noqa: RUF012 (a class-level declaration)
    conformance = {"reference": {"pressures": [2e5] * 6}}  # noqa: RUF012

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to forget."""

    def step(self, observation: Observation, reference: Reference) -> Command:
        target = reference["pressures"]
        if target.shape != (self.rig.n_channels,):
            raise ConfigError(f"the task's pressure programme has shape {target.shape}, "
                              f"expected ({self.rig.n_channels},) for channels "
                              f"{', '.join(self.rig.valve_channels)}")
        return Command(pressures=target)
