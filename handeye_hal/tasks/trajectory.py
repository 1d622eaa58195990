"""Joint-trajectory task: one joint follows a periodic reference, the others hold still."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.plant import Plant
from handeye_hal.plotting import time_plot, xy_plot
from handeye_hal.references import joint_fields
from handeye_hal.runlog import RunLog
from handeye_hal.signals import Signal
from handeye_hal.task import Task
from handeye_hal.tasks.metrics import tracking_metrics
from handeye_hal.types import Observation, Reference, RigDescription
from handeye_hal.units import Radians, Seconds

__all__ = ["JointTrajectoryTask"]


class JointTrajectoryTask(Task):
    """One joint follows a periodic trajectory; the others are asked to stay at ``hold``.

    Shapes, with ``u = 2π t / period`` and ``c = amplitude``:

    ``"sine"``
        ``θd = offset + c·sin(u)``: thesis figures 6.10 and 6.11 (period 2π s gives c·sin(t)).
    ``"sine-cos2-half"``
        ``θd = offset + c·sin(u)·cos²(u/2)``: the harder trajectory of section 6.4.2, a sine
        with a sharp maximum and a flat minimum (peak 0.65·c at u = π/3). The OCR of the
        thesis reads "sin(t) cos2(11t)"; cos²(11t) would modulate the motion at 3.5 Hz, far
        above what a 20 ms loop on a pneumatic arm can follow and leaving no "slopes" for
        the thesis's "less than 0.1° on the slope", so we read it as cos²(t/2).

    Metrics are taken over the last ``metric_periods`` whole periods (see
    :func:`tracking_metrics`), with a per-period RMS learning curve in the plots.

    Parameters
    ----------
    joint : int
        Index of the moving joint.
    shape : "sine" or "sine-cos2-half"
    amplitude : float
        [rad]; the thesis's ``c``.
    period : float
        [s]; ``2π`` gives the thesis's trajectories in t.
    offset : float
        Centre of the motion [rad].
    hold : float
        Position of the other joints [rad].
    metric_periods : int
        Number of final whole periods the metrics are taken over.
    """

    requires = frozenset({"robot"})

    def __init__(self, *, joint: int = 0, shape: Literal["sine", "sine-cos2-half"] = "sine",
                 amplitude: Radians = 0.5, period: Seconds = 2 * math.pi,
                 offset: Radians = 0.0, hold: Radians = 0.0, metric_periods: int = 1) -> None:
        if amplitude < 0:
            raise ConfigError(f"must be >= 0 rad, got {amplitude}", path="amplitude")
        if period <= 0:
            raise ConfigError(f"must be > 0 s, got {period}", path="period")
        if metric_periods < 1:
            raise ConfigError(f"must be >= 1, got {metric_periods}", path="metric_periods")
        self.joint = joint
        self.shape = shape
        self.amplitude = amplitude
        self.period = period
        self.offset = offset
        self.hold = hold
        self.metric_periods = metric_periods

    def profile(self, t: float) -> tuple[float, float, float]:
        """(θd, dθd/dt, d²θd/dt²) of the moving joint at time t [rad, rad/s, rad/s²]."""
        w = 2 * math.pi / self.period
        u = w * t
        c = self.amplitude
        if self.shape == "sine":
            return (self.offset + c * math.sin(u), c * w * math.cos(u),
                    -c * w * w * math.sin(u))
        # sin(u)·cos²(u/2) = (sin u + sin(2u)/2)/2
        return (self.offset + 0.5 * c * (math.sin(u) + 0.5 * math.sin(2 * u)),
                0.5 * c * w * (math.cos(u) + math.cos(2 * u)),
                -0.5 * c * w * w * (math.sin(u) + 2 * math.sin(2 * u)))

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        super().reset(rig, rng, plant, perception)
        if not 0 <= self.joint < rig.n_joints:
            raise ConfigError(
                f"joint index {self.joint} does not exist; the rig has {rig.n_joints} joints "
                f"({', '.join(rig.joint_names) or 'none'})", path="joint")
        limits = rig.joint_limits
        if limits is None:
            raise ConfigError("the rig describes no joint limits")
        samples = np.array([self.profile(t)[0] for t in np.linspace(0, self.period, 721)])
        low, high = float(samples.min()), float(samples.max())
        if low < limits.lower[self.joint] or high > limits.upper[self.joint]:
            raise ConfigError(
                f"the trajectory spans [{low:.4g}, {high:.4g}] rad, outside joint "
                f"{rig.joint_names[self.joint]!r}'s range [{limits.lower[self.joint]:.4g}, "
                f"{limits.upper[self.joint]:.4g}] rad; lower amplitude or move offset",
                path="amplitude")
        self._n = rig.n_joints

    reward_description = "−|θd − θ| of the task's joint [rad]"

    def reward(self, observation: Observation, reference: Reference,
               truth: Mapping[str, FloatArray]) -> float:
        if observation.joints is None or reference.q is None:
            return 0.0
        return -abs(float(reference.q[self.joint] - observation.joints.q[self.joint]))

    def reference_fields(self) -> tuple[Signal, ...]:
        return joint_fields(self.rig)

    def reference(self, t: float) -> Reference:
        q = np.full(self._n, self.hold)
        dq = np.zeros(self._n)
        ddq = np.zeros(self._n)
        q[self.joint], dq[self.joint], ddq[self.joint] = self.profile(t)
        return Reference(t=t, q=q, dq=dq, ddq=ddq)

    def _columns(self, log: RunLog) -> tuple[FloatArray, FloatArray, FloatArray]:
        return log["t"], log["q_ref"][:, self.joint], log["q"][:, self.joint]

    def _window(self, t: FloatArray) -> npt.NDArray[np.bool_]:
        """Boolean mask of the last ``metric_periods`` whole periods."""
        whole = math.floor((t[-1] + 1e-9) / self.period)
        periods = min(self.metric_periods, whole)
        if periods < 1:
            return np.ones_like(t, dtype=bool)  # shorter than one period: use all of it
        end = whole * self.period
        return (t >= end - periods * self.period - 1e-9) & (t < end - 1e-9)

    def metrics(self, log: RunLog) -> dict[str, float]:
        t, wanted, realised = self._columns(log)
        mask = self._window(t)
        speed = np.array([self.profile(float(x))[1] for x in t[mask]])
        out = tracking_metrics(t[mask], wanted[mask], realised[mask], self.period, speed)
        if "events" in log and np.any(log["events"] > 0):
            out.update(self.recovery(log))
        return out

    def recovery(self, log: RunLog) -> dict[str, float]:
        """How the error reacts to the first scenario event (e.g. a payload change).

        ``baseline_rms_deg``: mean RMS error of the (up to) three whole periods before the
        event. ``peak_rms_after_change_deg``: the worst whole period after it.
        ``recovery_periods``: whole periods after the event until one has an RMS error at
        most max(1.5·baseline, baseline + 0.25°); NaN if none does.
        """
        change = float(log["t"][np.argmax(log["events"] > 0)])
        periods, rms = self.learning_curve(log)
        first_after = math.ceil(change / self.period - 1e-9)
        before = rms[(periods < math.floor(change / self.period + 1e-9))][-3:]
        after = rms[periods >= first_after]
        if before.size == 0 or after.size == 0:
            return {"recovery_periods": math.nan}
        baseline = float(np.mean(before))
        threshold = max(1.5 * baseline, baseline + 0.25)
        recovered = np.flatnonzero(after <= threshold)
        return {"baseline_rms_deg": baseline, "peak_rms_after_change_deg": float(after.max()),
                "recovery_periods": float(recovered[0] + 1) if recovered.size else math.nan}

    def learning_curve(self, log: RunLog) -> tuple[FloatArray, FloatArray]:
        """RMS error [deg] of each whole period; returns (period index, rms)."""
        t, wanted, realised = self._columns(log)
        index = np.floor(t / self.period + 1e-9).astype(int)
        periods = np.arange(math.floor((t[-1] + 1e-9) / self.period))
        rms = np.array([
            np.sqrt(np.mean(np.degrees(realised[index == k] - wanted[index == k]) ** 2))
            for k in periods
        ])
        return periods.astype(float), rms

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        t, wanted, realised = self._columns(log)
        mask = self._window(t)
        name = log.signal("q").labels[self.joint]
        written = [
            time_plot(directory / "tracking.png", t,
                      [(f"{name} [deg]", [("wanted θd", np.degrees(wanted)),
                                          ("realised θ", np.degrees(realised))]),
                       ("error [deg]", [("θ − θd", np.degrees(realised - wanted))])],
                      title="joint tracking"),
            xy_plot(directory / "theta_vs_theta_d.png",
                    [("last periods", np.degrees(wanted[mask]), np.degrees(realised[mask]))],
                    title="realised against wanted angle", xlabel="θd [deg]",
                    ylabel="θ [deg]", diagonal=True),
        ]
        periods, rms = self.learning_curve(log)
        if periods.size > 1:
            written.append(time_plot(directory / "learning_curve.png", periods,
                                     [("RMS error [deg]", [("per period", rms)])],
                                     title="error per period", xlabel="period"))
        return written
