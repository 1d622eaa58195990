"""Scoring of ``oscar-time-to-contact`` from its log alone (so ``handeye metrics`` scores a
run again): the distance and velocity at each trial's τ = 0, and figures 5.16 and 5.17."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from handeye_hal.arrays import FloatArray
from handeye_hal.plotting import save_figure, time_plot
from handeye_hal.runlog import RunLog

__all__ = ["APPROACH", "CONTACT", "WATCH", "ttc_metrics", "ttc_plots"]

WATCH, APPROACH, CONTACT = 0, 1, 2
"""The task's phases: only watching, approaching, the tick of τ = 0."""


def _trial_ends(log: RunLog) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(trial, attempt, distance [m], velocity [m/s]) of every τ = 0."""
    at = log["task.phase"] == CONTACT
    return (log["task.trial"][at], log["task.attempt"][at], log["task.final_distance"][at],
            log["task.final_velocity"][at])


def ttc_metrics(log: RunLog, last: int, period: float) -> dict[str, float]:
    """Medians over the last ``last`` trials' first attempts, and the learning's pace."""
    trial, attempt, distance, velocity = _trial_ends(log)
    first = attempt == 0
    out: dict[str, float] = {"trials": float(len(np.unique(trial))),
                             "repeats": float(np.sum(~first))}
    if not first.any():
        return out
    d, v = distance[first][-last:], velocity[first][-last:]
    out["final_distance_mm"] = 1e3 * float(np.median(d))
    out["final_velocity_cm_per_tick"] = 100 * period * float(np.median(v))
    out["landed_below_1mm"] = float(np.mean(d < 1e-3))
    approaching = log["task.phase"] == APPROACH
    speed = np.linalg.norm(np.diff(log["truth.tool_position"], axis=0), axis=1)
    late = approaching[1:] & (log["task.trial"][1:] >= trial[first][-last:][0])
    out["approach_speed_cm_per_tick"] = 100 * float(np.mean(speed[late])) if late.any() \
        else math.nan
    # the first trial after which the median of 5 trials is below 1 mm
    running = [np.median(distance[first][max(0, k - 4):k + 1])
               for k in range(int(first.sum()))]
    below = np.nonzero(np.array(running) < 1e-3)[0]
    out["trials_to_1mm"] = float(below[0] + 1) if below.size else math.nan
    return out


def ttc_plots(log: RunLog, directory: Path) -> list[Path]:
    """The learning curve (distance and velocity at τ = 0 per trial) and the distance and
    speed profile of the last trials (figures 5.16, 5.17)."""
    trial, attempt, distance, velocity = _trial_ends(log)
    if not len(trial):
        return []
    first = attempt == 0
    period = float(log["t"][1] - log["t"][0]) if len(log["t"]) > 1 else 0.04
    ones = np.ones(int(first.sum()))
    paths = [time_plot(directory / "ttc-learning.png", trial[first],
                       [("‖d(τ=0)‖ [mm]", [("distance", 1e3 * distance[first]),
                                           ("wanted (thesis): 1 mm", ones)]),
                        ("‖ḋ(τ=0)‖ [cm/tick]",
                         [("velocity", 100 * period * velocity[first]),
                          ("wanted (thesis): 0.1 cm/tick", 0.1 * ones)])],
                       title="time to contact: distance and velocity at τ = 0 per trial "
                             "(first attempts)",
                       xlabel="trial", log_panels=(0, 1))]
    paths.append(_velocity_profiles(log, directory / "ttc-profile.png"))
    return paths


def _velocity_profiles(log: RunLog, path: Path) -> Path:
    """Figure 5.17: ḋx, ḋy, ḋz [cm/tick] against the ticks left, for the first trial and
    for the last first attempt that ended within the median distance."""
    trial, attempt, distance, _ = _trial_ends(log)
    first = attempt == 0
    late = trial[first][distance[first] <= np.median(distance[first])][-1]
    fig = Figure(figsize=(9, 3.4))
    axes = fig.subplots(1, 2, sharey=True, squeeze=False)[0]
    relative = log["truth.tool_position"] - log["truth.object_position"]
    for ax, index in zip(axes, (trial[first][0], late), strict=True):
        rows = np.nonzero((log["task.trial"] == index) & (log["task.attempt"] == 0) &
                          (log["task.phase"] >= APPROACH))[0]
        velocity = 100 * np.diff(relative[rows], axis=0)  # cm per tick: a row per tick
        left = log["task.tau"][rows[1:]] - np.arange(1, len(rows))
        for k, axis in enumerate("xyz"):
            ax.plot(left, velocity[:, k], ("-", "--", ":")[k], label=f"ḋ{axis}")
        ax.axhline(0.0, color="grey", linewidth=0.6)
        ax.invert_xaxis()
        ax.set_xlabel("τ [ticks left]")
        ax.set_title(f"trial {int(index)}: ‖d(τ=0)‖ = "
                     f"{1e3 * distance[first][trial[first] == index][0]:.1f} mm")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("camera velocity [cm/tick]")
    axes[0].legend(loc="lower left", fontsize="small")
    fig.suptitle("velocity during an approach: the first trial and a late one (fig. 5.17)")
    return save_figure(fig, path)
