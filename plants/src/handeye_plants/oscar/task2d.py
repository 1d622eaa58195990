"""The ICANN-91 trials: first reach, a second goal, a 45° camera turn, and one more goal.

The hand stays at the plant's ``altitude``. As in the paper, every trial starts from the
same "home" pose (the arm's pose at reset) with the object at the same place on the table,
off-centre in the image (the paper's target in the upper-right corner); before trial 3
the camera turns 45° in the hand, so trials 3 and 4 see that place elsewhere in the image.
A trial ends when the object's centre is within ``tolerance`` camera units of the image
centre (the true projection of its centre, lens effects included, not a measurement) and
the arm is at rest.

Metrics (the paper's numbers in brackets): ``cycles_to_first_reach`` (15-20 cycles),
``moves_second_trial`` (4 moves), ``cycles_to_reach_after_rotation`` (26 cycles),
``moves_after_rotation`` (3 moves). A cycle of the controller sends one set-point, so
cycles and moves are both counted as set-points sent; ``frames_to_first_reach`` counts
camera frames. The task publishes ``task.trial``, ``task.moves``, ``task.frames`` and
``task.reached`` (1 at the tick a trial ended reached); the metrics come from those.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Annotated, Any

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.plant import Plant
from handeye_hal.runlog import RunLog
from handeye_hal.scene import PlacesObject, PlacesRobot, require_adjustable, require_scene
from handeye_hal.signals import Signal
from handeye_hal.task import Task
from handeye_hal.types import Command, Observation, Reference, RigDescription
from handeye_hal.units import Radians, Seconds, Unit

__all__ = ["Icann2DTask"]


class Icann2DTask(Task):
    """Four trials of the ICANN-91 experiment (plant ``oscar`` with ``altitude``).

    Parameters
    ----------
    offsets : tuple of float
        Object placement of each trial relative to the hand at home, (dx, dy) pairs [m]
        (the same place four times in the paper).
    rotation : float
        Camera turn before trial 3 [rad].
    tolerance : float
        Reached within this many camera units ...
    camera_unit : float
        ... of this many pixels.
    timeout : float
        Longest trial [s].
    """

    requires = frozenset({"robot", "camera"})
    plant = "oscar"
    plant_parameters = MappingProxyType({"altitude": 0.35})
    conformance = MappingProxyType({"perception": {"object": {"name": "blob"}},
                                    "parameters": {"timeout": 0.5}, "period": 0.04})

    def __init__(self, *, offsets: Annotated[tuple[float, ...], Unit("m")] = (0.06, 0.04) * 4,
                 rotation: Radians = math.radians(45.0), tolerance: float = 0.5,
                 camera_unit: float = 32.0, timeout: Seconds = 60.0) -> None:
        if len(offsets) != 8:
            raise ConfigError("expected four (dx, dy) pairs", path="offsets")
        self.offsets = np.array(offsets).reshape(4, 2)
        self.rotation, self.tolerance, self.unit = rotation, tolerance, camera_unit
        self.timeout = timeout

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        super().reset(rig, rng, plant, perception)
        if rig.n_joints != 2:
            raise ConfigError("oscar-2d needs the planar set-up, a robot with two joints "
                              "(θ1, θ3): plant 'oscar' with altitude set (e.g. 0.35)")
        scene = require_scene("oscar-2d", plant, PlacesObject, PlacesRobot)
        require_adjustable("oscar-2d", plant, "camera_rotation")
        self._plant = scene
        self._trial = -1
        self._home = scene.truth()["q"]
        self._due = True
        self._reached = False
        self._over = False

    def direct(self, t: float) -> None:
        """Start the next trial: home pose, object beside the hand (camera turned for 3)."""
        if not self._due:
            return
        self._due = False
        self._trial += 1
        if self._trial == 2:
            self._plant.adjust("camera_rotation", self.rotation)
        self._plant.place_robot(self._home)
        hand = self._plant.truth()["tool_position"][:2]
        self._plant.place_object(*(hand + self.offsets[self._trial]))
        self._start, self._frames, self._moves, self._sequence = t, 0, 0, -1

    reward_description = "−distance of the object from the image centre [px] (truth)"

    def reward(self, observation: Observation, reference: Reference,
               truth: Mapping[str, FloatArray]) -> float:
        return -float(np.hypot(*truth["object_in_image"]))

    def reference(self, t: float) -> Reference:
        return Reference(t=t)

    def judge(self, observation: Observation, reference: Reference, command: Command,
              truth: Mapping[str, FloatArray]) -> None:
        self._reached = False
        if self.finished or observation.frame is None:
            return
        if observation.frame.sequence != self._sequence:
            self._sequence = observation.frame.sequence
            self._frames += 1
        if command.joints is not None:
            self._moves += 1
        x, y = truth["object_in_image"]
        resting = observation.joints is not None and not np.any(observation.joints.dq)
        self._reached = max(abs(x), abs(y)) < self.tolerance * self.unit and resting
        if self._reached or observation.t - self._start > self.timeout:
            self._due = self._trial < 3
            self._over = not self._due

    @property
    def finished(self) -> bool:
        return self._over

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("trial", "1", "index of the trial (0-3)"),
                Signal("moves", "1", "set-points sent in this trial so far"),
                Signal("frames", "1", "camera frames of this trial so far"),
                Signal("reached", "1", "1 at the tick the trial ended with the goal reached"))

    def diagnostics(self) -> dict[str, Any]:
        return {"trial": float(self._trial), "moves": float(self._moves),
                "frames": float(self._frames), "reached": float(self._reached)}

    def metrics(self, log: RunLog) -> dict[str, float]:
        reached = log["task.reached"] > 0
        trial = log["task.trial"]

        def at_reach(name: str, k: int) -> float:
            hit = reached & (trial == k)
            return float(log[f"task.{name}"][hit][0]) if hit.any() else math.nan

        return {"cycles_to_first_reach": at_reach("moves", 0),
                "moves_second_trial": at_reach("moves", 1),
                "cycles_to_reach_after_rotation": at_reach("moves", 2),
                "moves_after_rotation": at_reach("moves", 3),
                "frames_to_first_reach": at_reach("frames", 0)}
