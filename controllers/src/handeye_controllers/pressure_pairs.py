"""Agonist/antagonist pressure pairs at a constant total: the convention of pneumatic rigs.

Valves with two channels per joint, ordered (agonist, antagonist) joint by joint, the
agonist turning the joint positive; the total p1 + p2 of a joint is its stiffness.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.types import RigDescription

__all__ = ["PressurePairs"]


@dataclass(frozen=True)
class PressurePairs:
    """Checks a rig for pressure pairs and splits agonist pressures at a constant total.

    Attributes
    ----------
    total : float
        p1 + p2 of every joint [Pa].
    low, high : float
        The range each tube may take so that both tubes of a pair stay within the valves'
        range [Pa].
    """

    total: float
    low: float
    high: float

    @classmethod
    def for_rig(cls, rig: RigDescription, total_pressure: float) -> PressurePairs:
        if rig.n_channels != 2 * rig.n_joints:
            raise ConfigError(
                f"needs two valve channels per joint (agonist, antagonist); the rig has "
                f"{rig.n_joints} joints and {rig.n_channels} channels")
        low, high = rig.pressure_range
        if not 0 < total_pressure <= 2 * high:
            raise ConfigError(f"must be in (0, {2 * high:.6g}] Pa (twice the valves' highest "
                              f"set-point), got {total_pressure}", path="total_pressure")
        return cls(total=total_pressure, low=max(low, total_pressure - high),
                   high=min(high, total_pressure - low))

    def split(self, agonist: FloatArray) -> FloatArray:
        """Set-points (p1, p2) per joint, shape (2n,), from agonist pressures (n,) [Pa]."""
        p1 = np.clip(np.asarray(agonist, dtype=float), self.low, self.high)
        p = np.empty(2 * p1.size)
        p[0::2] = p1
        p[1::2] = np.clip(self.total - p1, self.low, self.high)
        return p
