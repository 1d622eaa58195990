"""Open-loop pressure programmes for pneumatic joints (thesis figures 6.3 and 6.5b).

The programme is sent as the reference field ``pressures`` ([Pa], one per valve channel;
channels ordered agonist, antagonist joint by joint) to an open-loop controller.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.plant import Plant
from handeye_hal.plotting import time_plot, xy_plot
from handeye_hal.references import pressure_field
from handeye_hal.runlog import RunLog
from handeye_hal.signals import Signal
from handeye_hal.task import Task
from handeye_hal.types import Observation, Reference, RigDescription
from handeye_hal.units import Pascals, Seconds

__all__ = ["PressureHysteresisTask", "branch_gap"]


def _triangle(phase: float) -> float:
    """Triangle wave of period 1 starting at 0 and rising: 0 → 1 → −1 → 0."""
    x = phase % 1.0
    if x < 0.25:
        return 4 * x
    if x < 0.75:
        return 2 - 4 * x
    return 4 * x - 4


def branch_gap(dp: FloatArray, theta: FloatArray) -> float:
    """Gap [unit of θ] between the falling and the rising branch of one cycle at Δp = 0.

    ``dp`` and ``theta`` cover one whole cycle of a triangle programme starting at Δp = 0;
    the rising branch is where Δp increases. Positive when the joint lags the pressure.
    """
    rising = np.gradient(dp) > 0
    values = {}
    for name, mask in (("up", rising), ("down", ~rising)):
        x, y = dp[mask], theta[mask]
        # points near the middle of the branch, away from the turning points
        middle = np.abs(x) < 0.5 * np.max(np.abs(dp))
        x, y = x[middle], y[middle]
        if x.size < 2:
            return math.nan
        order = np.argsort(x)
        values[name] = float(np.interp(0.0, x[order], y[order]))
    return values["down"] - values["up"]


class PressureHysteresisTask(Task):
    """Slow and fast pressure sweeps, then a step held for a long time.

    On joint ``joint`` (the others held at ``total_pressure/2`` per tube): a rest, then
    ``cycles`` triangle sweeps of the difference pressure Δp = p1 − p2 between
    ``±sweep_amplitude`` with period ``slow_period``, the same with ``fast_period``, then a
    step to Δp = ``step_difference`` held for ``hold`` seconds. p1 + p2 = ``total_pressure``
    throughout.

    Metrics: ``loop_width_deg_slow`` and ``loop_width_deg_fast`` (gap between the falling
    and rising branches of θ against Δp at Δp = 0 in the last cycle of each rate; see
    :func:`branch_gap`) and ``creep_deg_200s`` (how far θ moves from ``settle`` seconds
    after the step to the end of the hold).

    Parameters
    ----------
    joint : int
    total_pressure, sweep_amplitude, step_difference : float
        [Pa]
    slow_period, fast_period, hold, settle, rest : float
        [s]
    cycles : int
    """

    requires = frozenset({"robot", "valves"})

    def __init__(self, *, joint: int = 0, total_pressure: Pascals = 4.4e5,
                 sweep_amplitude: Pascals = 4.0e5, slow_period: Seconds = 40.0,
                 fast_period: Seconds = 4.0, cycles: int = 2,
                 step_difference: Pascals = 1.2e5, hold: Seconds = 200.0,
                 settle: Seconds = 10.0, rest: Seconds = 2.0) -> None:
        for key, value in (("total_pressure", total_pressure), ("slow_period", slow_period),
                           ("fast_period", fast_period), ("hold", hold), ("rest", rest)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        if not 0 < sweep_amplitude <= total_pressure:
            raise ConfigError(f"must be in (0, total_pressure], got {sweep_amplitude}",
                              path="sweep_amplitude")
        if abs(step_difference) > total_pressure:
            raise ConfigError("must not exceed total_pressure in magnitude",
                              path="step_difference")
        if not 0 <= settle < hold:
            raise ConfigError(f"must be in [0, hold), got {settle}", path="settle")
        if cycles < 1:
            raise ConfigError(f"must be >= 1, got {cycles}", path="cycles")
        self.joint = joint
        self.total = total_pressure
        self.amplitude = sweep_amplitude
        self.periods = (slow_period, fast_period)
        self.cycles = cycles
        self.step_difference = step_difference
        self.hold = hold
        self.settle = settle
        self.rest = rest
        slow_end = rest + cycles * slow_period
        fast_end = slow_end + cycles * fast_period
        self._phases = (rest, slow_end, fast_end, fast_end + hold)
        self._finished = False

    @property
    def duration(self) -> float:
        """Length of the whole programme [s]."""
        return self._phases[-1]

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        super().reset(rig, rng, plant, perception)
        if rig.n_channels != 2 * rig.n_joints:
            raise ConfigError(f"needs two valve channels per joint; the rig has "
                              f"{rig.n_joints} joints and {rig.n_channels} channels")
        if not 0 <= self.joint < rig.n_joints:
            raise ConfigError(f"joint index {self.joint} does not exist; the rig has "
                              f"{rig.n_joints} joints", path="joint")
        if self.total > 2 * rig.pressure_range[1]:
            raise ConfigError(f"exceeds twice the valves' highest set-point "
                              f"({rig.pressure_range[1]:.6g} Pa)", path="total_pressure")
        self._finished = False

    def difference_pressure(self, t: float) -> float:
        """Δp = p1 − p2 of the moving joint at time t [Pa]."""
        rest, slow_end, fast_end, _ = self._phases
        if t < rest:
            return 0.0
        if t < slow_end:
            return self.amplitude * _triangle((t - rest) / self.periods[0])
        if t < fast_end:
            return self.amplitude * _triangle((t - slow_end) / self.periods[1])
        return self.step_difference

    reward_description = "0: an open-loop measurement has no goal"

    def reward(self, observation: Observation, reference: Reference,
               truth: Mapping[str, FloatArray]) -> float:
        return 0.0

    def reference_fields(self) -> tuple[Signal, ...]:
        return (pressure_field(self.rig, "the pressure programme, sent open loop"),)

    def reference(self, t: float) -> Reference:
        self._finished = t >= self._phases[-1]
        half = 0.5 * self.total
        p = np.full(self.rig.n_channels, half)
        dp = self.difference_pressure(t)
        p[2 * self.joint] = half + 0.5 * dp
        p[2 * self.joint + 1] = half - 0.5 * dp
        low, high = self.rig.pressure_range
        return Reference(t=t, fields={"pressures": np.clip(p, low, high)})

    @property
    def finished(self) -> bool:
        return self._finished

    def _columns(self, log: RunLog) -> tuple[FloatArray, FloatArray, FloatArray]:
        p_cmd = log["p_cmd"]
        dp = p_cmd[:, 2 * self.joint] - p_cmd[:, 2 * self.joint + 1]
        return log["t"], dp, log["q"][:, self.joint]

    def _cycle(self, t: FloatArray, rate: int) -> NDArray[np.bool_]:
        start = self._phases[1 + rate] - self.periods[rate]
        return (t >= start) & (t < self._phases[1 + rate])

    def metrics(self, log: RunLog) -> dict[str, float]:
        t, dp, theta = self._columns(log)
        out = {}
        for rate, key in ((0, "loop_width_deg_slow"), (1, "loop_width_deg_fast")):
            mask = self._cycle(t, rate)
            out[key] = branch_gap(dp[mask], np.degrees(theta[mask])) if mask.any() else math.nan
        step = self._phases[2]
        settled = np.interp(step + self.settle, t, theta)
        period = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        if t[-1] >= step + self.hold - 1.5 * period:
            out["creep_deg_200s"] = float(np.degrees(theta[-1] - settled))
        else:
            out["creep_deg_200s"] = math.nan
        return out

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        t, dp, theta = self._columns(log)
        series = []
        for rate, label in ((0, f"slow ({self.periods[0]:g} s cycle)"),
                            (1, f"fast ({self.periods[1]:g} s cycle)")):
            mask = self._cycle(t, rate)
            if mask.any():
                series.append((label, dp[mask] / 1e3, np.degrees(theta[mask])))
        written = []
        if series:
            written.append(xy_plot(directory / "theta_vs_dp.png", series,
                                   title="pressure-position hysteresis (cf. thesis fig. 6.5b)",
                                   xlabel="Δp = p1 − p2 [kPa]", ylabel="θ [deg]"))
        after = t >= self._phases[2]
        if np.count_nonzero(after) > 1:
            written.append(time_plot(directory / "creep.png", t[after] - self._phases[2],
                                     [("θ [deg]", [("after the step", np.degrees(theta[after]))])],
                                     title="settling after a pressure step (cf. fig. 6.3)",
                                     xlabel="time since the step [s]"))
        return written
