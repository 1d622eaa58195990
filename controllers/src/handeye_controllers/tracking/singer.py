"""The Singer manoeuvring-target model in a Kalman filter (seed 002, eqs. 1-3).

The target's acceleration is a zero-mean random process with autocorrelation
``E[a(t)a(t+τ)] = σm²·exp(−β|τ|)`` (eq. 1). Per axis the state (x, ẋ, ẍ) evolves as

    F = [[1, T, (βT − 1 + e^{−βT})/β²],
         [0, 1, (1 − e^{−βT})/β],
         [0, 0, e^{−βT}]]                                         (eq. 2)

and only the position is measured, ``z = x + w`` (eq. 3). The process noise is the exact
discretisation of the continuous model ``ȧ = −β a + √(2β)·σm·ν`` (Van Loan's method, with
scipy's matrix exponential), so no series truncation limits the sampling times.

The filter estimates the past state (the image was taken a reaction time ago); the
present position is predicted with eq. 2 and no noise over the reaction time RT.
Baselines in the same interface: a constant-velocity (second-order) filter and no filter.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from filterpy.kalman import KalmanFilter

from handeye_hal.arrays import FloatArray

__all__ = ["ConstantVelocityTracker", "RawTracker", "SingerTracker", "singer_noise",
           "singer_transition"]


def singer_transition(T: float, beta: float) -> FloatArray:
    """Eq. 2's transition matrix (3, 3) for sampling time T [s] and manoeuvring rate β [1/s].

    β → 0 gives constant acceleration, β → ∞ constant velocity (acceleration forgotten).

    >>> np.round(singer_transition(0.1, 2.0), 6).tolist()[0]
    [1.0, 0.1, 0.004683]
    """
    if T <= 0 or beta < 0:
        raise ValueError(f"expected T > 0 s and beta >= 0 1/s, got T = {T}, beta = {beta}")
    if beta * T < 1e-6:  # the series limit avoids cancellation
        return np.array([[1.0, T, T * T / 2], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    e = math.exp(-beta * T)
    return np.array([[1.0, T, (beta * T - 1 + e) / beta**2],
                     [0.0, 1.0, (1 - e) / beta],
                     [0.0, 0.0, e]])


def singer_noise(T: float, beta: float, sigma_m: float) -> FloatArray:
    """Process-noise covariance (3, 3) of one step, exact for the continuous Singer model."""
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -beta]])
    q = np.zeros((3, 3))
    q[2, 2] = 2 * beta * sigma_m**2
    block = np.zeros((6, 6))
    block[:3, :3], block[:3, 3:], block[3:, 3:] = -a, q, a.T
    van_loan = scipy.linalg.expm(block * T)
    phi = van_loan[3:, 3:].T
    return phi @ van_loan[:3, 3:]


class _Tracker:
    """Two independent axes of one filter; positions in m, time in s."""

    order: int

    def __init__(self, period: float, measurement_noise: float) -> None:
        if period <= 0 or measurement_noise <= 0:
            raise ValueError("period and measurement_noise must be > 0")
        self.period = period
        self.filters = [self._make(period, measurement_noise) for _ in range(2)]
        self.started = False

    def _make(self, period: float, noise: float) -> KalmanFilter:
        raise NotImplementedError

    def update(self, z: FloatArray | None) -> None:
        """One frame: predict one period, then correct with the measured position (2,)."""
        for k, kf in enumerate(self.filters):
            if not self.started and z is not None:
                kf.x = np.zeros((self.order, 1))
                kf.x[0, 0] = z[k]
                continue
            kf.predict()
            if z is not None:
                kf.update(np.array([[z[k]]]))
        self.started = self.started or z is not None

    @property
    def estimate(self) -> FloatArray:
        """Filtered position (2,) [m] at the time of the last frame."""
        return np.array([kf.x[0, 0] for kf in self.filters])

    def predict(self, horizon: float) -> FloatArray:
        """Position (2,) [m] ``horizon`` seconds after the last frame (no process noise)."""
        return np.array([(self._transition(horizon) @ kf.x)[0, 0] for kf in self.filters])

    def nees(self, truth: FloatArray) -> float:
        """Normalised estimation error squared of the positions against ``truth`` (2,)."""
        total = 0.0
        for kf, x in zip(self.filters, truth, strict=True):
            error = kf.x[0, 0] - x
            total += error * error / kf.P[0, 0]
        return total

    def _transition(self, horizon: float) -> FloatArray:
        raise NotImplementedError


class SingerTracker(_Tracker):
    """Singer-model Kalman filter per axis.

    Parameters
    ----------
    period : float
        Time between frames T [s].
    sigma_m : float
        Standard deviation of the target's acceleration [m/s²].
    beta : float
        Manoeuvring rate [1/s].
    measurement_noise : float
        Standard deviation of a position measurement σw [m].
    """

    order = 3

    def __init__(self, period: float, sigma_m: float, beta: float,
                 measurement_noise: float) -> None:
        if sigma_m <= 0 or beta < 0:
            raise ValueError(f"expected sigma_m > 0 and beta >= 0, got {sigma_m}, {beta}")
        self.sigma_m, self.beta = sigma_m, beta
        super().__init__(period, measurement_noise)

    def _make(self, period: float, noise: float) -> KalmanFilter:
        kf = KalmanFilter(dim_x=3, dim_z=1)
        kf.F = singer_transition(period, self.beta)
        kf.Q = singer_noise(period, self.beta, self.sigma_m)
        kf.H = np.array([[1.0, 0.0, 0.0]])
        kf.R = np.array([[noise**2]])
        kf.P = np.diag([noise**2, 1.0, self.sigma_m**2])
        return kf

    @property
    def acceleration(self) -> FloatArray:
        """Filtered acceleration (2,) [m/s²] at the time of the last frame."""
        return np.array([kf.x[2, 0] for kf in self.filters])

    def _transition(self, horizon: float) -> FloatArray:
        return singer_transition(horizon, self.beta) if horizon > 0 else np.eye(3)


class ConstantVelocityTracker(_Tracker):
    """The second-order baseline: constant velocity with white-noise acceleration σa [m/s²]."""

    order = 2

    def __init__(self, period: float, sigma_a: float, measurement_noise: float) -> None:
        if sigma_a <= 0:
            raise ValueError(f"expected sigma_a > 0, got {sigma_a}")
        self.sigma_a = sigma_a
        super().__init__(period, measurement_noise)

    def _make(self, period: float, noise: float) -> KalmanFilter:
        T = period
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.F = np.array([[1.0, T], [0.0, 1.0]])
        kf.Q = self.sigma_a**2 * np.array([[T**4 / 4, T**3 / 2], [T**3 / 2, T**2]])
        kf.H = np.array([[1.0, 0.0]])
        kf.R = np.array([[noise**2]])
        kf.P = np.diag([noise**2, 1.0])
        return kf

    def _transition(self, horizon: float) -> FloatArray:
        return np.array([[1.0, horizon], [0.0, 1.0]])


class RawTracker:
    """No filter: the last measurement is the estimate and the prediction."""

    def __init__(self) -> None:
        self._last = np.full(2, np.nan)

    def update(self, z: FloatArray | None) -> None:
        if z is not None:
            self._last = np.asarray(z, dtype=float)

    @property
    def estimate(self) -> FloatArray:
        return self._last

    def predict(self, horizon: float) -> FloatArray:
        return self._last
