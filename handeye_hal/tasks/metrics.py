"""Tracking metrics shared by joint-trajectory tasks.

All functions take uniformly sampled series of shape (N,) in SI units (rad, s).
"""

from __future__ import annotations

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["loop_area", "tracking_lag", "tracking_metrics"]


def loop_area(x: FloatArray, y: FloatArray) -> float:
    """Area enclosed by the closed curve (x, y) [unit of x times unit of y] (shoelace formula).

    The curve is closed from its last point back to its first. Parts traversed in opposite
    directions cancel, as for any signed area; the absolute value is returned.

    >>> s = np.linspace(0, 2 * np.pi, 2001)
    >>> round(loop_area(np.cos(s), np.sin(s)), 4)  # unit circle
    3.1416
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.size < 3:
        return 0.0
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def tracking_lag(t: FloatArray, wanted: FloatArray, realised: FloatArray,
                 max_lag: float) -> float:
    """Delay [s] of ``realised`` behind ``wanted`` that maximises their cross-correlation.

    Searches shifts from 0 to ``max_lag`` seconds in steps of the sample period; the result
    is refined by a parabola through the best shift and its neighbours.
    """
    if t.size < 4:
        return float("nan")
    dt = float(np.median(np.diff(t)))
    a = wanted - wanted.mean()
    b = realised - realised.mean()
    shifts = np.arange(0, max(2, round(max_lag / dt)) + 1)
    shifts = shifts[shifts < a.size - 2]
    scores = np.array([np.dot(a[: a.size - k], b[k:]) / (a.size - k) for k in shifts])
    k = int(np.argmax(scores))
    offset = 0.0
    if 0 < k < len(scores) - 1:
        left, mid, right = scores[k - 1 : k + 2]
        denominator = left - 2 * mid + right
        if denominator != 0:
            offset = 0.5 * (left - right) / denominator
    return float((shifts[k] + offset) * dt)


def tracking_metrics(t: FloatArray, wanted: FloatArray, realised: FloatArray,
                     period: float, wanted_speed: FloatArray | None = None) -> dict[str, float]:
    """Error metrics of one joint following a periodic trajectory, in degrees and seconds.

    Returns ``rms_error_deg``, ``max_error_deg``, ``lag_s`` (delay of the realised motion),
    ``hysteresis_area_deg2`` (area of realised against wanted angle over the samples given,
    which should span whole periods) and, when the wanted speed (shape (N,), rad/s) is
    given, ``error_extrema_deg`` (mean absolute error where the wanted speed is below 20 %
    of its peak: near the extrema) and ``error_slope_deg`` (where it is above 60 %: on the
    slopes).
    """
    error = np.degrees(realised - wanted)
    out = {
        "rms_error_deg": float(np.sqrt(np.mean(error**2))),
        "max_error_deg": float(np.max(np.abs(error))),
        "lag_s": tracking_lag(t, wanted, realised, max_lag=period / 4),
        "hysteresis_area_deg2": loop_area(np.degrees(wanted), np.degrees(realised)),
    }
    if wanted_speed is not None:
        speed = np.abs(wanted_speed)
        peak = float(np.max(speed)) if speed.size else 0.0
        extrema, slopes = speed < 0.2 * peak, speed > 0.6 * peak
        out["error_extrema_deg"] = (float(np.mean(np.abs(error[extrema])))
                                    if extrema.any() else float("nan"))
        out["error_slope_deg"] = (float(np.mean(np.abs(error[slopes])))
                                  if slopes.any() else float("nan"))
    return out
