"""Slow, stateful rubber effects, updated once per control period (user functions are stateless).

All three act on the effective tube diameters of (6.2), as section 6.2.2 explains them:

hysteresis (6.6-6.9)
    ``D1 = D(1 − κ·h)``, ``D2 = D(1 + κ·h)``: the agonist is the weaker tube while the joint
    moves positive and the stronger while it moves negative, so the effect opposes motion
    and the pressure-position curve forms a loop. The direction state ``h ∈ [−1, 1]`` follows
    the direction of motion smoothly, over a characteristic angle ``θ_h``
    (``dh/dθ = (sign(dθ) − h)/θ_h``, solved exactly per period), so it keeps its memory at
    rest (figure 6.5a). The loop widens with the rate of pressure change because the
    joint's dynamics lag the pressure more the faster it changes (figure 6.5b).
creep
    Each tube's diameter grows slowly with its pressure, ``D·(1 + c)`` with
    ``dc/dt = (β·p/p_supply − c)/τ_c``: after a pressure step the joint keeps settling in
    the direction of the step (about 1° over 200 s, figure 6.3 right).
thermal drift
    An asymmetry ``δ`` of the pair, ``D1·(1 + δ)``, ``D2·(1 − δ)``, growing at
    ``thermal_drift_rate`` [1/s] (figure 6.6); it can also be set directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["RubberEffects", "RubberState"]


@dataclass(frozen=True)
class RubberEffects:
    """Parameters of the slow effects; see the module docstring.

    Attributes
    ----------
    hysteresis : bool
    kappa : float
        Relative diameter change ΔD/D of the hysteresis [1].
    theta_h : float
        Angle over which the direction state settles [rad].
    creep : bool
    beta : float
        Creep strain per unit relative pressure [1].
    tau_creep : float
        Creep time constant [s].
    """

    hysteresis: bool = True
    kappa: float = 0.02
    theta_h: float = math.radians(2.0)
    creep: bool = True
    beta: float = 0.17
    tau_creep: float = 70.0


class RubberState:
    """Direction, creep and thermal states of ``n`` joints (tubes ordered agonist, antagonist)."""

    def __init__(self, n: int, effects: RubberEffects) -> None:
        self.effects = effects
        self.direction = np.zeros(n)
        self.creep = np.zeros(2 * n)
        self.thermal = np.zeros(n)
        self.thermal_rate = 0.0

    def diameters(self, nominal: FloatArray) -> FloatArray:
        """Effective diameters [m], shape (2n,), from nominal diameters (n,) [m]."""
        k = self.effects.kappa if self.effects.hysteresis else 0.0
        d1 = nominal * (1 - k * self.direction) * (1 + self.thermal) * (1 + self.creep[0::2])
        d2 = nominal * (1 + k * self.direction) * (1 - self.thermal) * (1 + self.creep[1::2])
        out = np.empty(2 * nominal.size)
        out[0::2], out[1::2] = d1, d2
        return out

    def update(self, dtheta: FloatArray, mean_pressure: FloatArray, supply: float,
               dt: float) -> None:
        """Advance by one period: joints moved ``dtheta`` [rad] under ``mean_pressure`` [Pa]."""
        e = self.effects
        if e.hysteresis:
            target = np.sign(dtheta)
            decay = np.exp(-np.abs(dtheta) / e.theta_h)
            self.direction = target + (self.direction - target) * decay
        if e.creep:
            goal = e.beta * mean_pressure / supply
            self.creep = goal + (self.creep - goal) * math.exp(-dt / e.tau_creep)
        self.thermal = self.thermal + self.thermal_rate * dt

    def as_arrays(self) -> dict[str, FloatArray]:
        return {"rubber.direction": self.direction.copy(), "rubber.creep": self.creep.copy(),
                "rubber.thermal": self.thermal.copy(),
                "rubber.thermal_rate": np.array([self.thermal_rate])}

    def restore(self, state: dict[str, FloatArray]) -> None:
        self.direction = np.array(state["rubber.direction"], dtype=float)
        self.creep = np.array(state["rubber.creep"], dtype=float)
        self.thermal = np.array(state["rubber.thermal"], dtype=float)
        self.thermal_rate = float(state["rubber.thermal_rate"][0])
