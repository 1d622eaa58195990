"""θ, θ' and θ'' from noisy samples by an orthonormal-polynomial fit (thesis appendix B.5).

Over a sliding window of the newest samples, polynomials orthogonal *on the data*
are built with Forsythe's three-term recurrence::

    p_-1 = 0,  p_0 = 1,  p_{i+1}(x) = (x − a_{i+1})·p_i(x) − b_i·p_{i−1}(x)
    a_{i+1} = Σ x p_i² / Σ p_i²,   b_i = Σ p_i² / Σ p_{i−1}²

so the normal equations are diagonal: ``c_i = Σ y p_i / Σ p_i²``, each coefficient is
found on its own and the residual falls as ``χ²_n = χ²_{n−1} − w_nn c_n²`` (B.51) - degrees
are added one at a time. Time is scaled to [−1, 1] over the window, which keeps the fit
well conditioned (Hayes). The degree is the one with the smallest residual mean square
``χ²_n/(N − n − 1)`` up to ``max_degree``, or fixed. Value and derivatives at the newest
time come from differentiating the recurrence; their variances from the independent
coefficient variances ``s²/w_ii``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["DerivativeEstimate", "PolynomialDerivatives", "fit_derivatives"]


@dataclass(frozen=True)
class DerivativeEstimate:
    """Value, first and second derivative at one time, with their variances.

    Units: those of the samples (e.g. rad), per second, per second squared.
    """

    value: float
    rate: float
    acceleration: float
    variance: tuple[float, float, float]
    degree: int


def fit_derivatives(t: FloatArray, y: FloatArray, at: float, *, max_degree: int = 3,
                    degree: int | None = None, min_degree: int = 2) -> DerivativeEstimate:
    """Fit ``y(t)`` and return value and derivatives at time ``at``.

    Without a fixed ``degree`` the degree in ``[min_degree, max_degree]`` with the smallest
    residual mean square is used.

    >>> t = np.linspace(0.0, 0.3, 16)
    >>> e = fit_derivatives(t, 1 + 2 * t + 3 * t**2, at=0.3)
    >>> round(e.value, 6), round(e.rate, 6), round(e.acceleration, 6)
    (1.87, 3.8, 6.0)
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = t.size
    top = max_degree if degree is None else degree
    top = max(0, min(top, n - 2))
    centre, half = 0.5 * (t[0] + t[-1]), 0.5 * (t[-1] - t[0]) or 1.0
    x = (t - centre) / half
    xa = (at - centre) / half
    # Values of p_i on the data, and p_i, p_i', p_i'' at the evaluation point.
    p_prev, p = np.zeros(n), np.ones(n)
    e_prev, e = np.zeros(3), np.array([1.0, 0.0, 0.0])
    norm_prev = 1.0
    chi2 = float(y @ y)
    terms: list[tuple[float, float, FloatArray]] = []  # (c_i, w_ii, p_i at `at` with derivs)
    best: tuple[float, int] = (np.inf, min(min_degree, top))
    for i in range(top + 1):
        if i > 0:
            a = float(x @ (p * p)) / float(p @ p)
            b = float(p @ p) / norm_prev if i > 1 else 0.0
            norm_prev = float(p @ p)
            p_prev, p = p, (x - a) * p - b * p_prev
            value = (xa - a) * e[0] - b * e_prev[0]
            first = e[0] + (xa - a) * e[1] - b * e_prev[1]
            second = 2 * e[1] + (xa - a) * e[2] - b * e_prev[2]
            e_prev, e = e, np.array([value, first, second])
        w = float(p @ p)
        if w <= 1e-300:
            break
        c = float(y @ p) / w
        chi2 -= w * c * c  # (B.51)
        terms.append((c, w, e.copy()))
        dof = n - i - 1
        if dof > 0:
            rms = max(chi2, 0.0) / dof
            if degree is None and i >= min(min_degree, top) and rms < best[0] * (1 - 1e-9):
                best = (rms, i)
    chosen = top if degree is not None else best[1]
    used = terms[: chosen + 1]
    dof = max(n - chosen - 1, 1)
    estimate = np.zeros(3)
    for c, _, e_i in used:
        estimate += c * e_i
    # residual mean square from the chosen fit (recomputed exactly, not by recurrence)
    fitted = _evaluate_on_data(x, used)
    residual = y - fitted
    s2 = float(residual @ residual) / dof
    variance = np.zeros(3)
    for _, w, e_i in used:
        variance += s2 / w * e_i**2
    scale = np.array([1.0, 1.0 / half, 1.0 / half**2])
    estimate *= scale
    variance *= scale**2
    return DerivativeEstimate(value=float(estimate[0]), rate=float(estimate[1]),
                              acceleration=float(estimate[2]),
                              variance=(float(variance[0]), float(variance[1]),
                                        float(variance[2])), degree=chosen)


def _evaluate_on_data(x: FloatArray, used: list[tuple[float, float, FloatArray]]) -> FloatArray:
    """The fitted polynomial on the data points (rebuilding p_i by the same recurrence)."""
    n = x.size
    p_prev, p = np.zeros(n), np.ones(n)
    norm_prev = 1.0
    out = np.zeros(n)
    for i, (c, _, _) in enumerate(used):
        if i > 0:
            a = float(x @ (p * p)) / float(p @ p)
            b = float(p @ p) / norm_prev if i > 1 else 0.0
            norm_prev = float(p @ p)
            p_prev, p = p, (x - a) * p - b * p_prev
        out += c * p
    return out


class PolynomialDerivatives:
    """Keeps a sliding window of samples and estimates derivatives at the newest one.

    Parameters
    ----------
    window : int
        Samples in the fit (at a 20 ms period, 15 samples span 0.28 s).
    max_degree : int
        Highest polynomial degree tried; the best residual mean square wins.
    degree : int, optional
        Fix the degree instead.
    """

    def __init__(self, window: int = 15, max_degree: int = 3, degree: int | None = None) -> None:
        if window < 3:
            raise ValueError(f"window must be >= 3 samples, got {window}")
        if (degree if degree is not None else max_degree) < 2:
            raise ValueError("the degree must be >= 2 to estimate a second derivative")
        self.window = window
        self.max_degree = max_degree
        self.degree = degree
        self._t: deque[float] = deque(maxlen=window)
        self._y: deque[float] = deque(maxlen=window)

    def reset(self) -> None:
        self._t.clear()
        self._y.clear()

    def update(self, t: float, y: float) -> DerivativeEstimate:
        """Add a sample at time ``t`` [s] and estimate at ``t``.

        With fewer than three samples the rate and acceleration are 0 with infinite variance.
        """
        self._t.append(float(t))
        self._y.append(float(y))
        if len(self._t) < 3:
            rate = (self._y[-1] - self._y[0]) / (self._t[-1] - self._t[0]) \
                if len(self._t) == 2 else 0.0
            return DerivativeEstimate(float(y), rate, 0.0, (0.0, np.inf, np.inf), 0)
        degree = None if self.degree is None else min(self.degree, len(self._t) - 2)
        return fit_derivatives(np.array(self._t), np.array(self._y), at=float(t),
                               max_degree=min(self.max_degree, len(self._t) - 2),
                               degree=degree)
