"""The pressure grid of a digital valve command (the servo-drive units' 11 bits, thesis 6.3)."""

from __future__ import annotations

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["quantise"]


def quantise(pressures: FloatArray, high: float, bits: int) -> FloatArray:
    """Round pressures [Pa] to the ``bits``-bit grid over [0, ``high``] [Pa]."""
    counts = 2**bits - 1
    return np.round(np.asarray(pressures, dtype=float) / high * counts) * (high / counts)
