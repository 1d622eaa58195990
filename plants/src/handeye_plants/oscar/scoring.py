"""Metrics and plots of the positioning task (thesis 4.3.1), from the run's log alone.

The task publishes ``task.error`` (the hand's offset from the grasp position [m]) at every
tick where a move ended, ``task.goal`` and ``task.goal_done``; from these the table of
errors per goal and move is rebuilt. A goal the controller left after fewer moves (it
judged the goal reached) keeps its hand where the last move ended: that error counts for
the remaining moves too, so the later moves' means are not over the hard goals only.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.plotting import time_plot, xy_plot
from handeye_hal.runlog import RunLog

__all__ = ["error_table", "positioning_metrics", "positioning_plots", "recovery"]


def error_table(log: RunLog, steps: int) -> tuple[FloatArray, FloatArray]:
    """Distance and horizontal distance [m] of each finished goal after each move:
    two arrays of shape (goals, steps), NaN where a goal had no move at all."""
    goal, done = log["task.goal"], log["task.goal_done"] > 0
    error = log["task.error"]
    finished = goal[done].astype(int)
    distance = np.full((finished.size, steps), np.nan)
    lateral = np.full((finished.size, steps), np.nan)
    ended = np.all(np.isfinite(error), axis=1)
    for row, g in enumerate(finished):
        moves = error[ended & (goal == g)][:steps]
        if len(moves) == 0:
            continue
        held = np.vstack([moves, np.repeat(moves[-1:], steps - len(moves), axis=0)])
        distance[row] = np.linalg.norm(held, axis=1)
        lateral[row] = np.linalg.norm(held[:, :2], axis=1)
    return distance, lateral


def _tail_mean(values: FloatArray, last: int) -> float:
    """Mean of the finite values among the last ``last`` [m]; NaN when there are none."""
    tail = values[-last:]
    return float(np.nanmean(tail)) if np.any(np.isfinite(tail)) else math.nan


def recovery(first: FloatArray, rotate_after: int) -> float:
    """Goals after the camera turned until the one-move error is back: the 10-goal mean
    at most 1.5× the mean of the 50 goals before the turn; NaN if it never is."""
    before = first[max(0, rotate_after - 50):rotate_after]
    if before.size == 0 or len(first) <= rotate_after:
        return math.nan
    threshold = 1.5 * float(np.nanmean(before))
    after = first[rotate_after:]
    for i in range(len(after) - 9):
        if np.nanmean(after[i:i + 10]) <= threshold:
            return float(i)
    return math.nan


def positioning_metrics(log: RunLog, *, steps: int, last: int, rotate_after: int,
                        label: str) -> dict[str, float]:
    """``error_step<k>_m`` and ``error_step<k>_lateral_m`` (means over the last ``last``
    goals), ``goals_done``, the goal image ``goal_*_px`` and, with a camera turn,
    ``goals_to_recover_<label>`` (judged on the horizontal error after one move: the turn
    changes the lateral part of the mapping; the height, from the area, does not care)."""
    distance, lateral = error_table(log, steps)
    out = {}
    for k in range(steps):
        out[f"error_step{k + 1}_m"] = _tail_mean(distance[:, k], last)
        out[f"error_step{k + 1}_lateral_m"] = _tail_mean(lateral[:, k], last)
    out["goals_done"] = float(len(distance))
    goal_image = _goal_image(log)[-1]
    out.update(goal_x_px=float(goal_image[0]), goal_y_px=float(goal_image[1]),
               goal_area_px=float(goal_image[2]))  # (the area in px^2; the name stays)
    if rotate_after:
        out[f"goals_to_recover_{label}"] = recovery(lateral[:, 0], rotate_after)
    return out


def _goal_image(log: RunLog) -> FloatArray:
    """ξd (N, 3) of every tick: the reference fields ``goal_position`` [px] and
    ``goal_area`` [px^2] (runs recorded before the typed references: ``task.goal_image``)."""
    if "ref.goal_position" in log:
        return np.c_[log["ref.goal_position"], log["ref.goal_area"]]
    return log["task.goal_image"]


def positioning_plots(log: RunLog, directory: Path, *, steps: int, perceiver: str
                      ) -> list[Path]:
    """``positioning_errors.png`` (cf. figure 4.7) and ``camera_view.png`` (the object
    approaching its goal position in the image during the last finished goal)."""
    distance, lateral = error_table(log, steps)
    if len(distance) < 2:
        return []
    goals = np.arange(len(distance), dtype=float)
    written = [time_plot(directory / "positioning_errors.png", goals,
                         [("error [mm]", [(f"after step {k + 1}", 1e3 * distance[:, k])
                                          for k in range(steps)]),
                          ("horizontal error [mm]", [(f"after step {k + 1}", 1e3 * lateral[:, k])
                                                     for k in range(steps)])],
                         title="positioning error against goal number (cf. fig. 4.7)",
                         xlabel="goal")]
    centre = f"features.{perceiver}.centre"
    if centre in log:
        goal = log["task.goal"]
        last_goal = goal == goal[log["task.goal_done"] > 0][-1]
        seen, wanted = log[centre][last_goal], _goal_image(log)[last_goal][-1]
        written.append(xy_plot(directory / "camera_view.png",
                               [("object in the image", seen[:, 0], seen[:, 1]),
                                ("goal ξd", wanted[:1], wanted[1:2])],
                               title="the object approaching its goal position (cf. fig. 4.11)",
                               xlabel="x [px]", ylabel="y [px]", equal=True))
    return written
