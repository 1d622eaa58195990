"""The positioning task of thesis section 4.3.1: goals at random places, from random starts.

For each goal the disc is put at a random place on the table in the reach space and the
arm at a random start from which the camera sees it. The controller then makes moves;
after each move, when the arm has come to rest, the task records the positioning error:
the distance between the hand and the grasp position straight above the object at
``grasp_height``. After ``steps`` moves (or ``timeout`` seconds) the next goal begins; a
goal the controller stopped early counts its last error for the remaining steps.

The goal handed to the controller is ``Reference.target = ξd = (x_d, y_d, A_d)``: where
[px from the image centre] and how large [px] the object appears from the grasp position,
measured by rendering the scene from there (so the lens effects are included: the
optical-centre offset puts the object about (46, −32) px off the image centre), at reset
and again after the camera turns in the hand (the goal image is shown again).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.plant import Plant
from handeye_hal.plotting import time_plot, xy_plot
from handeye_hal.task import Task
from handeye_hal.types import Command, Observation, Reference, RigDescription
from handeye_plants.oscar.kinematics import inverse_kinematics
from handeye_plants.oscar.plant import OscarPlant

__all__ = ["PositioningTask"]


class PositioningTask(Task):
    """Random goals for the eye-in-hand camera (OSCAR plant only).

    Parameters
    ----------
    goals : int
        Number of goals; the task ends after the last.
    steps : int
        Moves per goal.
    grasp_height : float
        Height of the hand above the object at the goal [m].
    reach : tuple of float
        (nearest, farthest) horizontal distance of goals from the base axis [m].
    sweep : float
        Largest angle of goals from the x axis [rad].
    start_offset : float
        Largest horizontal distance of a start above the object [m].
    start_heights : tuple of float
        (lowest, highest) start height above the table [m].
    timeout : float
        Longest time for one goal [s].
    settle : float
        Time the arm stays where the last move of a goal ended before the next goal begins
        [s]: long enough for the controller to take a frame exposed there, so it learns
        from the last move too (moves it starts meanwhile are cut off by the next start).
    last : int
        Goals at the end the metrics average over.
    rotate_after : int
        Turn the camera in the hand by ``rotation`` after this many goals (0: never), as in
        thesis figure 4.9; the metric ``goals_to_recover_<label>`` counts the goals until
        the horizontal error after one move is back (mean of 10 goals at most 1.5× the mean
        of the 50 goals before the turn).
    rotation : float
        [rad]
    label : str
        Suffix of the recovery metric (e.g. "fine" or "coarse").
    """

    requires = frozenset({"robot", "camera"})
    plant = "oscar"

    def __init__(self, *, goals: int = 800, steps: int = 3, grasp_height: float = 0.30,
                 reach: tuple[float, float] = (0.65, 0.9), sweep: float = 0.6,
                 start_offset: float = 0.08, start_heights: tuple[float, float] = (0.35, 0.5),
                 timeout: float = 10.0, settle: float = 0.1, last: int = 100,
                 rotate_after: int = 0,
                 rotation: float = math.radians(45.0), label: str = "run") -> None:
        if goals < 1 or steps < 1 or last < 1:
            raise ConfigError("goals, steps and last must be >= 1")
        if not 0 < reach[0] < reach[1]:
            raise ConfigError(f"expected 0 < nearest < farthest, got {reach}", path="reach")
        self.goals, self.steps, self.grasp_height = goals, steps, grasp_height
        self.reach, self.sweep = reach, sweep
        self.start_offset, self.start_heights = start_offset, start_heights
        if settle < 0:
            raise ConfigError(f"must be >= 0 s, got {settle}", path="settle")
        self.timeout, self.settle, self.last = timeout, settle, last
        if rotate_after < 0 or (rotate_after and rotate_after >= goals):
            raise ConfigError(f"must be in [0, goals), got {rotate_after}", path="rotate_after")
        self.rotate_after, self.rotation, self.label = rotate_after, rotation, label

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None) -> None:
        super().reset(rig, rng, plant)
        if not isinstance(plant, OscarPlant):
            raise ConfigError("oscar-positioning places objects in an OSCAR scene; use "
                              "plant 'oscar'")
        self._plant = plant
        self._rng = rng
        self.goal = self._goal_features()
        self.errors = np.full((self.goals, self.steps), np.nan)  # Euclidean [m]
        self.lateral = np.full((self.goals, self.steps), np.nan)  # horizontal part [m]
        self._goal = -1
        self._next_goal(0.0)

    def _goal_features(self) -> FloatArray:
        """ξd (3,): the object's centre [px, from the image centre] and area [px] seen from
        the grasp position (thresholded like the controllers' vision, at grey level 128)."""
        plant = self._plant
        saved = plant.get_state()
        plant.place_object(0.8, 0.0)
        plant.place_robot(inverse_kinematics([0.8, 0.0, self.grasp_height]))
        mask = plant.frame().image > 128
        plant.set_state(saved)
        rows, cols = np.nonzero(mask)
        height, width = mask.shape
        return np.array([cols.mean() - width / 2, rows.mean() - height / 2, float(rows.size)])

    def _next_goal(self, t: float) -> None:
        self._goal += 1
        if self._goal >= self.goals:
            return
        if self.rotate_after and self._goal == self.rotate_after:
            self._plant.adjust("camera_rotation", self.rotation)
            self.goal = self._goal_features()
        rng = self._rng
        rho = rng.uniform(*self.reach)
        phi = rng.uniform(-self.sweep, self.sweep)
        target = np.array([rho * math.cos(phi), rho * math.sin(phi)])
        self._plant.place_object(*target)
        offset = rng.uniform(-self.start_offset, self.start_offset, 2)
        height = rng.uniform(*self.start_heights)
        self._plant.place_robot(inverse_kinematics([*(target + offset), height]))
        self._target = np.array([*target, self.grasp_height])
        self._step = 0
        self._moving = False
        self._goal_start = t
        self._done_at: float | None = None

    def reference(self, t: float) -> Reference:
        return Reference(t=t, target=self.goal.copy())

    def update(self, observation: Observation, reference: Reference, command: Command,
               truth: Mapping[str, FloatArray]) -> None:
        if self._goal >= self.goals or observation.joints is None:
            return
        at_rest = not np.any(np.abs(observation.joints.dq) > 1e-9)
        if self._moving and at_rest and self._step < self.steps:  # a move has ended
            offset = truth["tool_position"] - self._target
            self.errors[self._goal, self._step] = float(np.linalg.norm(offset))
            self.lateral[self._goal, self._step] = float(np.linalg.norm(offset[:2]))
            self._step += 1
        self._moving = (not at_rest) or command.joints is not None
        if self._step >= self.steps or observation.t - self._goal_start > self.timeout:
            # let the controller see where the last move ended (and learn from it) first
            if self._done_at is None:
                self._done_at = observation.t
            if observation.t - self._done_at >= self.settle - 1e-9:
                self._hold_last_error()
                self._next_goal(observation.t)

    def _hold_last_error(self) -> None:
        """A goal the controller left after fewer than ``steps`` moves (it judged it
        reached) keeps its hand where the last move ended: that is its error after the
        remaining steps too, so the later steps' means are not over the hard goals only."""
        for table in (self.errors, self.lateral):
            row = table[self._goal]
            made = np.flatnonzero(np.isfinite(row))
            if made.size:
                row[made[-1] + 1:] = row[made[-1]]

    @property
    def finished(self) -> bool:
        return self._goal >= self.goals

    def signals(self) -> dict[str, float]:
        return {"goal": float(self._goal), "step": float(self._step)}

    def metrics(self, log: Mapping[str, FloatArray]) -> dict[str, float]:
        done = self.errors[: max(self._goal, 0)]
        lateral = self.lateral[: len(done)]
        out = {}
        for k in range(self.steps):
            out[f"error_step{k + 1}_m"] = _tail_mean(done[:, k], self.last)
            out[f"error_step{k + 1}_lateral_m"] = _tail_mean(lateral[:, k], self.last)
        out["goals_done"] = float(len(done))
        out.update(goal_area_px=float(self.goal[2]), goal_x_px=float(self.goal[0]),
                   goal_y_px=float(self.goal[1]))
        if self.rotate_after:
            # the turn changes the lateral part of the mapping; the height (from the area)
            # does not care, and its larger scatter would hide the effect
            out[f"goals_to_recover_{self.label}"] = self._recovery(lateral[:, 0])
        return out

    def _recovery(self, first: FloatArray) -> float:
        """Goals after the camera turned until the one-move error is back (see above)."""
        k = self.rotate_after
        before = first[max(0, k - 50):k]
        if before.size == 0 or len(first) <= k:
            return math.nan
        threshold = 1.5 * float(np.nanmean(before))
        after = first[k:]
        for i in range(len(after) - 9):
            if np.nanmean(after[i:i + 10]) <= threshold:
                return float(i)
        return math.nan

    def plot(self, log: Mapping[str, FloatArray], directory: Path) -> list[Path]:
        done = self.errors[: max(self._goal, 0)]
        if len(done) < 2:
            return []
        goals = np.arange(len(done), dtype=float)
        written = [time_plot(directory / "positioning_errors.png", goals,
                             [("error [mm]", [(f"after step {k + 1}", 1e3 * done[:, k])
                                              for k in range(self.steps)]),
                              ("horizontal error [mm]", [
                                  (f"after step {k + 1}", 1e3 * self.lateral[:len(done), k])
                                  for k in range(self.steps)])],
                             title="positioning error against goal number (cf. fig. 4.7)",
                             xlabel="goal")]
        if "ctrl.blob_x" in log:
            last_goal = log["task.goal"] == log["task.goal"][-1] - 1
            if np.any(last_goal):
                written.append(xy_plot(directory / "camera_view.png",
                                       [("object in the image", log["ctrl.blob_x"][last_goal],
                                         log["ctrl.blob_y"][last_goal]),
                                        ("goal ξd", self.goal[:1], self.goal[1:2])],
                                       title="the object approaching its goal position "
                                             "(cf. fig. 4.11)", xlabel="x [px]",
                                       ylabel="y [px]", equal=True))
        return written


def _tail_mean(values: FloatArray, last: int) -> float:
    """Mean of the finite values among the last ``last`` [m]; NaN when there are none."""
    tail = values[-last:]
    return float(np.nanmean(tail)) if np.any(np.isfinite(tail)) else math.nan
