"""The positioning task of thesis section 4.3.1: goals at random places, from random starts.

For each goal the disc is put at a random place on the table in the reach space and the
arm at a random start from which the camera sees it. The controller then makes moves;
after each move, when the arm has come to rest, the task records the positioning error:
the distance between the hand and the grasp position straight above the object at
``grasp_height``. After ``steps`` moves (or ``timeout`` seconds) the next goal begins; a
goal the controller stopped early counts its last error for the remaining steps.

The goal handed to the controller is ξd = (x_d, y_d, A_d), the reference fields
``goal_position`` (x_d, y_d) and ``goal_area`` A_d: where [px from the image centre] and
how large [px^2] the object appears from the grasp position,
measured with the controller's own perceiver (label ``perceiver``) on the scene rendered
from there (so the lens effects are included: the optical-centre offset puts the object
about (46, −32) px off the image centre), at the start and again after the camera turns
in the hand (the goal image is shown again).

The task places objects and starts in ``direct`` (before each tick is sensed), judges the
moves in ``judge`` and publishes what it saw: ``task.error`` (the hand's offset from the
grasp position when a move ended), ``task.goal``, ``task.goal_done``; the metrics are
computed from those alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.plant import Plant
from handeye_hal.runlog import RunLog
from handeye_hal.scene import (
    PlacesHand,
    PlacesObject,
    RendersView,
    require_adjustable,
    require_scene,
)
from handeye_hal.signals import Signal
from handeye_hal.task import Task
from handeye_hal.types import Command, Observation, Reference, RigDescription
from handeye_hal.units import Meters, Radians, Seconds, Unit
from handeye_plants.oscar.scoring import positioning_metrics, positioning_plots

__all__ = ["PositioningTask"]


class PositioningTask(Task):
    """Random goals for the eye-in-hand camera, on any plant that places the object and
    the hand (``place_object``, ``place_hand``) and renders the view: OSCAR, or an arm
    from its description (plant ``arm``).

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
    perceiver : str
        Label of the perceiver that measures the goal image (the controller's).
    goal_place : (x, y)
        Where on the table the object is put to measure the goal image [m].
    """

    requires = frozenset({"robot", "camera"})
    plant = "oscar"
    conformance = MappingProxyType({"perception": {"object": {"name": "blob"}},
                                    "parameters": {"goals": 3, "timeout": 0.5},
                                    "period": 0.04})

    def __init__(self, *, goals: int = 800, steps: int = 3, grasp_height: Meters = 0.30,
                 reach: Annotated[tuple[float, float], Unit("m")] = (0.65, 0.9),
                 sweep: Radians = 0.6, start_offset: Meters = 0.08,
                 start_heights: Annotated[tuple[float, float], Unit("m")] = (0.35, 0.5),
                 timeout: Seconds = 10.0, settle: Seconds = 0.1, last: int = 100,
                 rotate_after: int = 0, rotation: Radians = math.radians(45.0),
                 label: str = "run", perceiver: str = "object",
                 goal_place: Annotated[tuple[float, float], Unit("m")] = (0.8, 0.0)) -> None:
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
        self.perceiver, self.goal_place = perceiver, goal_place

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        super().reset(rig, rng, plant, perception)
        scene = require_scene("oscar-positioning", plant, PlacesObject, PlacesHand,
                              RendersView)
        if self.rotate_after:
            require_adjustable("oscar-positioning", plant, "camera_rotation")
        if self.perceiver not in self.perception.labels:
            raise ConfigError(f"measures the goal image with the perceiver {self.perceiver!r}"
                              f", which the scenario lacks; add [perception.{self.perceiver}] "
                              "with name = 'blob'", path="perceiver")
        self._plant = scene
        self._rng = rng
        self.goal = np.full(3, np.nan)  # ξd, measured in the first direct()
        self._goal = -1
        self._due = True  # the next goal is to be placed (in direct)
        self._step = 0
        self._moving = False
        self._error = np.full(3, np.nan)
        self._goal_done = False
        self._over = False

    def _goal_features(self) -> FloatArray:
        """ξd (3,): the object's centre [px, from the image centre] and area [px] seen from
        the grasp position, measured by the controller's perceiver."""
        plant = self._plant
        saved = plant.get_state()
        try:
            plant.place_object(*self.goal_place)
            plant.place_hand(np.array([*self.goal_place, self.grasp_height]))
            seen = self.perception.measure(self.perceiver, plant.render_view())
        finally:
            plant.set_state(saved)
        if not seen["visible"]:
            raise ConfigError(f"the perceiver {self.perceiver!r} does not see the object from "
                              "the grasp position; check its threshold", path="perceiver")
        return np.array([*seen["centre"], float(seen["area"])])

    def direct(self, t: float) -> None:
        """Place the next goal's object and start (and turn the camera when it is time)."""
        if not self._due:
            return
        self._due = False
        self._goal += 1
        if self.rotate_after and self._goal == self.rotate_after:
            self._plant.adjust("camera_rotation", self.rotation)
            self.goal = self._goal_features()
        elif self._goal == 0:
            self.goal = self._goal_features()
        rng = self._rng
        rho = rng.uniform(*self.reach)
        phi = rng.uniform(-self.sweep, self.sweep)
        target = np.array([rho * math.cos(phi), rho * math.sin(phi)])
        self._plant.place_object(*target)
        offset = rng.uniform(-self.start_offset, self.start_offset, 2)
        height = rng.uniform(*self.start_heights)
        self._plant.place_hand(np.array([*(target + offset), height]))
        self._target = np.array([*target, self.grasp_height])
        self._step = 0
        self._moving = False
        self._goal_start = t
        self._done_at: float | None = None

    reward_description = "−‖hand − grasp position‖ [m] (truth)"

    def reward(self, observation: Observation, reference: Reference,
               truth: Mapping[str, FloatArray]) -> float:
        return -float(np.linalg.norm(truth["tool_position"] - self._target))

    def reference_fields(self) -> tuple[Signal, ...]:
        return (Signal("goal_position", "px", "ξd's centre: the object seen from the grasp "
                       "position, from the image centre", (2,), ("x", "y")),
                Signal("goal_area", "px^2", "ξd's area: the object's area seen from the grasp "
                       "position"))

    def reference(self, t: float) -> Reference:
        return Reference(t=t, fields={"goal_position": self.goal[:2],
                                      "goal_area": self.goal[2]})

    def judge(self, observation: Observation, reference: Reference, command: Command,
              truth: Mapping[str, FloatArray]) -> None:
        self._error = np.full(3, np.nan)
        self._goal_done = False
        if self._over or observation.joints is None:
            return
        at_rest = not np.any(np.abs(observation.joints.dq) > 1e-9)
        if self._moving and at_rest and self._step < self.steps:  # a move has ended
            self._error = truth["tool_position"] - self._target
            self._step += 1
        self._moving = (not at_rest) or command.joints is not None
        if self._step >= self.steps or observation.t - self._goal_start > self.timeout:
            # let the controller see where the last move ended (and learn from it) first
            if self._done_at is None:
                self._done_at = observation.t
            if observation.t - self._done_at >= self.settle - 1e-9:
                self._goal_done = True
                self._over = self._goal + 1 >= self.goals
                self._due = not self._over

    @property
    def finished(self) -> bool:
        return self._over

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("goal", "1", "index of the goal"),
                Signal("step", "1", "moves judged for this goal so far"),
                Signal("error", "m", "hand minus grasp position when a move ended (NaN at "
                       "other ticks)", (3,), ("x", "y", "z")),
                Signal("goal_done", "1", "1 at the tick the task left the goal"))

    def diagnostics(self) -> dict[str, Any]:
        return {"goal": float(self._goal), "step": float(self._step), "error": self._error,
                "goal_done": float(self._goal_done)}

    def metrics(self, log: RunLog) -> dict[str, float]:
        return positioning_metrics(log, steps=self.steps, last=self.last,
                                   rotate_after=self.rotate_after, label=self.label)

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        return positioning_plots(log, directory, steps=self.steps, perceiver=self.perceiver)
