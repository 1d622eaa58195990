"""The visual state, its interpolator and the criterionator (thesis 5.3-5.5.1).

Time is counted in control ticks (the thesis's "ticks"). Along each axis the camera-object
distance is approximated locally by a quadratic ``d(t) = a0 + a1·t + a2·t²``; the camera
measures it up to an unknown constant (eq. 5.28), as

    ξx = x/√A,  ξy = y/√A,  ξz = 1/√A                                      (5.22-5.26)

(x, y the object's centre from the image centre [px], A its area [px²]), so ξ0 = c·a0,
ξ1 = c·a1 with the same c, and every criterion in ratios ξ0/ξ1 holds in the image.

Stopping at rest on the object exactly when the time to contact τ (= τd − t[i]) runs out,
along an order-n approach d ∝ (τ − t)^n, means (theorem 5.2, eq. 5.30)

    ξ0 / ξ1 = −τ / n.

The criterionator picks the order the motion has now (5.35, rounded up, at least 2),
n = −τ·ξ1/ξ0, and the acceleration that puts the next tick on that approach: with
ξ0' = ξ0 + ξ1 + ξ2 and ξ1' = ξ1 + 2ξ2 one tick later, ξ0'/ξ1' = −(τ − 1)/n gives

    ξ2d = −(n·ξ0 + (n + τ − 1)·ξ1) / (n + 2(τ − 1))                        (5.34)

and the next visual set-point (5.33)

    ξ0d = ξ0 + ξ1 + ξ2d,   ξ1d = ξ1 + 2·ξ2d.

Derivation and check: docs/controllers.md ("time-to-contact").
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from handeye_controllers.learning.derivatives import fit_derivatives
from handeye_hal.arrays import FloatArray

__all__ = ["VisualInterpolator", "criterionator", "approach_order", "visual_state"]


def visual_state(x: float, y: float, area: float) -> FloatArray:
    """(ξx, ξy, ξz) (3,) of a blob at (x, y) [px from the image centre] of ``area`` [px²]."""
    root = math.sqrt(area)
    return np.array([x / root, y / root, 1.0 / root])


def approach_order(xi0: FloatArray, xi1: FloatArray, remaining: float, *,
                   largest: float = 10.0) -> FloatArray:
    """n (3,) of eq. 5.35: the order of the approach the motion is on, rounded up (the
    ⌈ ⌉ of 5.35), in [2, ``largest``]. At least 2 because an order-n approach meets the
    stopping criteria d = ḋ = … = 0 only for the n lowest derivatives (5.4): n = 1 would
    arrive at full speed. An axis slower than that (or at rest, or moving away) is asked
    for the constant-deceleration approach, which first speeds it up."""
    with np.errstate(divide="ignore", invalid="ignore"):
        n = -remaining * np.asarray(xi1) / np.asarray(xi0)
    n = np.where(np.isfinite(n), np.ceil(n - 1e-9), 2.0)
    return np.clip(n, 2.0, largest)


def criterionator(xi0: FloatArray, xi1: FloatArray, remaining: float, *,
                  order: FloatArray | float | None = None
                  ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(ξ0d, ξ1d, ξ2d) of the next tick (eqs. 5.33-5.35), each (3,).

    ``remaining`` is τ = τd − t[i] [ticks] (≥ 1); ``order`` fixes n (e.g. 2, lemma 5.2)
    instead of eq. 5.35.
    """
    xi0, xi1 = np.asarray(xi0, dtype=float), np.asarray(xi1, dtype=float)
    tau = max(float(remaining), 1.0)
    n = approach_order(xi0, xi1, tau) if order is None else \
        np.broadcast_to(np.asarray(order, dtype=float), xi0.shape)
    xi2 = -(n * xi0 + (n + tau - 1.0) * xi1) / (n + 2.0 * (tau - 1.0))
    return xi0 + xi1 + xi2, xi1 + 2.0 * xi2, xi2


class VisualInterpolator:
    """ξ0 and ξ1 [per tick] of the newest tick from a quadratic fit over the last
    ``window`` measured ticks (appendix B.5's orthonormal polynomials); a tick whose frame
    showed no complete blob is skipped, and the fit extrapolated over it."""

    def __init__(self, window: int = 5) -> None:
        if window < 3:
            raise ValueError(f"window must be >= 3 ticks for a quadratic, got {window}")
        self.window = window
        self._ticks: deque[int] = deque(maxlen=window)
        self._values: deque[FloatArray] = deque(maxlen=window)

    def clear(self) -> None:
        self._ticks.clear()
        self._values.clear()

    def add(self, tick: int, xi: FloatArray) -> None:
        self._ticks.append(tick)
        self._values.append(np.asarray(xi, dtype=float))

    @property
    def ready(self) -> bool:
        return len(self._ticks) >= 3

    def estimate(self, tick: int) -> tuple[FloatArray, FloatArray]:
        """(ξ0, ξ1) (3,) each at ``tick``."""
        t = np.array(self._ticks, dtype=float)
        values = np.array(self._values)
        degree = 2 if len(t) >= 4 else 1
        xi0, xi1 = np.empty(3), np.empty(3)
        for k in range(3):
            fit = fit_derivatives(t, values[:, k], float(tick), degree=degree)
            xi0[k], xi1[k] = fit.value, fit.rate
        return xi0, xi1
