"""Visual-servo tasks of the soft manipulator (seed 003, section III-C, figures 5-8).

Each tells the controller, in the reference fields ``target_index`` k and
``desired_position`` (x*, y*), to bring target k of the ``template`` perceiver to
(x*, y*) [px from the image centre]; the targets are the
perceiver's own (its ``targets``, picked in the first frame), so the scenario names them
once. The tasks judge from the truth: the scene point under each target's pixel in the
first frame, projected into the current view (the perceiver's own estimate is in the log
beside it).

* ``soft-point-to-point`` (figure 5): the targets one after another, each until it has
  been within ``tolerance`` of the image centre for ``dwell`` seconds (or ``timeout``).
* ``soft-fixation-push`` (figure 6): hold target 0 at the centre while pushes act on the
  body (``pushes``: a list of [start, push_x, push_y, duration], each rising and falling
  over ``ramp`` seconds).
* ``soft-infinity`` (figures 7, 8): target 0 follows an "∞" of desired positions (a
  lemniscate of Gerono through the image centre) for ``cycles`` cycles of ``period``; the
  error is the distance to the path, as the paper defines it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.plant import Plant
from handeye_hal.plotting import time_plot, xy_plot
from handeye_hal.runlog import RunLog
from handeye_hal.scene import ProjectsView, require_adjustable, require_scene
from handeye_hal.signals import Signal
from handeye_hal.task import Task
from handeye_hal.types import Command, Observation, Reference, RigDescription
from handeye_hal.units import Seconds

__all__ = ["FixationPushTask", "InfinityTask", "PointToPointTask"]

CONFORMANCE_PERCEPTION = {"scene": {"name": "template", "targets": [[0.0, 0.0]]}}


class _ImageServoTask(Task):
    """What the three share: the perceiver's targets, their truth, the signals."""

    requires = frozenset({"valves", "camera"})
    plant = "soft-manipulator"

    def __init__(self, *, perceiver: str = "scene") -> None:
        self.perceiver = perceiver

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        super().reset(rig, rng, plant, perception)
        name = type(self).__name__
        scene = require_scene(name, plant, ProjectsView)
        perceiver = self.perception.perceivers.get(self.perceiver)
        points = getattr(perceiver, "target_points", None)
        if points is None or len(points) == 0:
            raise ConfigError(f"{name} moves the targets of a `template` perceiver labelled "
                              f"{self.perceiver!r}: add [perception.{self.perceiver}] with "
                              "name = \"template\" and targets = [[x, y], ...]")
        self._plant = scene
        self.points = np.array(points, dtype=float)
        self.anchors = np.array([scene.view_point((x, y)) for x, y in self.points])
        self._out: dict[str, ArrayLike] = {s.name: np.full(s.shape, np.nan)
                                           for s in self.signals()}

    reward_description = "−the task's error [px] (truth; 0 while there is none)"

    def reward(self, observation: Observation, reference: Reference,
               truth: Mapping[str, FloatArray]) -> float:
        error = float(np.asarray(self._out.get("error", np.nan)))
        return -error if math.isfinite(error) else 0.0

    def reference_fields(self) -> tuple[Signal, ...]:
        return (Signal("target_index", "1", "which of the perceiver's targets to move"),
                Signal("desired_position", "px", "where that target is wanted, from the "
                       "image centre", (2,), ("x", "y")))

    @staticmethod
    def goal(t: float, index: int, desired: FloatArray) -> Reference:
        """The reference: target ``index`` wanted at ``desired`` (2,) [px]."""
        return Reference(t=t, fields={"target_index": float(index),
                                      "desired_position": desired})

    def true_targets(self) -> FloatArray:
        """Where the targets' scene points are in the current view (K, 2) [px]."""
        return self._plant.image_position(self.anchors)

    def signals(self) -> tuple[Signal, ...]:
        k = len(getattr(self, "points", [[0, 0]]))
        return (Signal("true_targets", "px", "the targets' true positions (x, y)", (k, 2)),
                Signal("error", "px", "the task's error (see the task)"))

    def diagnostics(self) -> Mapping[str, ArrayLike]:
        return self._out


class PointToPointTask(_ImageServoTask):
    """The targets to the image centre in turn (seed 003, figure 5).

    Parameters
    ----------
    tolerance : float
        Reached within this distance of the centre [px] (the paper: 10).
    dwell : float
        ... held this long [s].
    timeout : float
        Longest time for one target [s].
    perceiver : str
    """

    conformance = MappingProxyType({"perception": CONFORMANCE_PERCEPTION, "duration": 0.5,
                                    "period": 0.05})

    def __init__(self, *, tolerance: float = 10.0, dwell: Seconds = 0.5,
                 timeout: Seconds = 30.0, perceiver: str = "scene") -> None:
        super().__init__(perceiver=perceiver)
        if not (tolerance > 0 and dwell >= 0 and timeout > 0):
            raise ConfigError("tolerance and timeout must be > 0, dwell >= 0")
        self.tolerance, self.dwell, self.timeout = tolerance, dwell, timeout

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        super().reset(rig, rng, plant, perception)
        self._active, self._since, self._inside = 0, 0.0, math.nan
        self._out = self._signals(np.full((len(self.points), 2), np.nan), math.nan, 0.0)

    def _signals(self, truth: FloatArray, error: float, left: float) -> dict[str, ArrayLike]:
        return {"true_targets": truth, "error": error, "active": float(self._active),
                "left": left}

    def reference(self, t: float) -> Reference:
        index = min(self._active, len(self.points) - 1)
        return self.goal(t, index, np.zeros(2))

    def judge(self, observation: Observation, reference: Reference, command: Command,
              truth: Mapping[str, FloatArray]) -> None:
        t = observation.t
        positions = self.true_targets()
        if self.finished:
            self._out = self._signals(positions, math.nan, 0.0)
            return
        error = float(np.hypot(*positions[self._active]))
        if error < self.tolerance:
            self._inside = t if math.isnan(self._inside) else self._inside
        else:
            self._inside = math.nan
        reached = not math.isnan(self._inside) and t - self._inside >= self.dwell
        left = 1.0 if reached else (-1.0 if t - self._since >= self.timeout else 0.0)
        self._out = self._signals(positions, error, left)
        if left:
            self._active, self._since, self._inside = self._active + 1, t, math.nan

    @property
    def finished(self) -> bool:
        return self._active >= len(self.points)

    def signals(self) -> tuple[Signal, ...]:
        return (*super().signals(),
                Signal("active", "1", "the target being brought to the centre"),
                Signal("left", "1", "1: the target was reached at this tick, −1: timed out"))

    def metrics(self, log: RunLog) -> dict[str, float]:
        left, error, t = log["task.left"], log["task.error"], log["t"]
        done = np.nonzero(left != 0)[0]
        reached = left[done] > 0
        starts = np.r_[t[0], t[done][:-1]]
        out = {"targets_reached": float(np.sum(reached)),
               "targets": float(log["task.true_targets"].shape[1]),
               "error_at_reach_max_px": float(np.max(error[done])) if done.size else math.nan,
               "time_to_reach_mean_s": float(np.mean((t[done] - starts)[reached]))
               if reached.any() else math.nan}
        for k, i in enumerate(done):
            out[f"error_target{k + 1}_px"] = float(error[i])
        return out

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        return [time_plot(directory / "point_to_point.png", log["t"],
                          [("error [px]", [("active target to the centre", log["task.error"]),
                                           ("tolerance", np.full(len(log["t"]),
                                                                 self.tolerance))]),
                           ("target", [("active", log["task.active"])])],
                          title="point-to-point: the targets to the image centre (fig. 5)")]


class FixationPushTask(_ImageServoTask):
    """Target 0 held at the centre while the body is pushed (seed 003, figure 6).

    Parameters
    ----------
    pushes : list of [start s, push_x N, push_y N, duration s]
        Each push rises over ``ramp``, holds, and falls over ``ramp`` within its duration.
    ramp : float
        [s]
    perceiver : str
    """

    conformance = MappingProxyType({"perception": CONFORMANCE_PERCEPTION, "duration": 0.5,
                                    "period": 0.05, "parameters": {"pushes": [[0.1, 0.05, 0.0,
                                                                               0.3]]}})

    def __init__(self, *, pushes: Sequence[Sequence[float]] = ((5.0, 0.08, 0.0, 6.0),
                                                              (15.0, 0.0, -0.08, 6.0)),
                 ramp: Seconds = 1.0, perceiver: str = "scene") -> None:
        super().__init__(perceiver=perceiver)
        self.pushes = np.asarray(pushes, dtype=float).reshape(-1, 4)
        if np.any(self.pushes[:, 3] <= 0) or ramp < 0:
            raise ConfigError("every push needs a duration > 0 s and ramp >= 0 s",
                              path="pushes")
        self.ramp = ramp

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        super().reset(rig, rng, plant, perception)
        require_adjustable(type(self).__name__, plant, "push_x", "push_y")

    def push_at(self, t: float) -> FloatArray:
        """The push (x, y) [N] at ``t`` [s]."""
        force = np.zeros(2)
        for start, fx, fy, duration in self.pushes:
            ramp = min(self.ramp, duration / 2)
            into, left = t - start, start + duration - t
            level = 0.0 if into < 0 or left < 0 else \
                min(1.0, into / ramp if ramp else 1.0, left / ramp if ramp else 1.0)
            force += level * np.array([fx, fy])
        return force

    def direct(self, t: float) -> None:
        force = np.clip(self.push_at(t), -0.3, 0.3)
        self._plant.adjust("push_x", float(force[0]))
        self._plant.adjust("push_y", float(force[1]))

    def reference(self, t: float) -> Reference:
        return self.goal(t, 0, np.zeros(2))

    def judge(self, observation: Observation, reference: Reference, command: Command,
              truth: Mapping[str, FloatArray]) -> None:
        positions = self.true_targets()
        push = self.push_at(observation.t)
        self._out = {"true_targets": positions, "error": float(np.hypot(*positions[0])),
                     "push": push}

    def signals(self) -> tuple[Signal, ...]:
        return (*super().signals(),
                Signal("push", "N", "the push on the body's middle", (2,), ("x", "y")))

    def metrics(self, log: RunLog) -> dict[str, float]:
        error, push = log["task.error"], np.hypot(*log["task.push"].T)
        pushed = push > 0
        return {"max_error_px": float(np.nanmax(error)),
                "rms_error_px": float(np.sqrt(np.nanmean(error**2))),
                "max_error_pushed_px": float(np.nanmax(error[pushed])) if pushed.any()
                else math.nan}

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        push = log["task.push"]
        return [time_plot(directory / "fixation.png", log["t"],
                          [("error [px]", [("target from the centre", log["task.error"])]),
                           ("push [N]", [("x", push[:, 0]), ("y", push[:, 1])])],
                          title="fixation under an external push (fig. 6)")]


class InfinityTask(_ImageServoTask):
    """Target 0 along an "∞" in the image (seed 003, figures 7 and 8).

    The desired position is (A·sin φ, B·sin φ·cos φ), φ = 2π·t/``period``: through the
    centre at t = 0, as the paper's path starts at its crossing.

    Parameters
    ----------
    width, height : float
        A and B [px].
    period : float
        One cycle [s] (the paper: 135 s for three).
    cycles : int
    windows : table of name -> [start, end]
        Time windows [s] with their own RMS and maximum error (e.g. the load's).
    perceiver : str
    """

    conformance = MappingProxyType({"perception": CONFORMANCE_PERCEPTION, "duration": 0.5,
                                    "period": 0.05, "parameters": {"period": 1.0}})

    def __init__(self, *, width: float = 120.0, height: float = 70.0, period: Seconds = 45.0,
                 cycles: int = 3, windows: Mapping[str, Sequence[float]] | None = None,
                 perceiver: str = "scene") -> None:
        super().__init__(perceiver=perceiver)
        if not (width > 0 and height > 0 and period > 0 and cycles >= 1):
            raise ConfigError("width, height and period must be > 0, cycles >= 1")
        self.width, self.height, self.period, self.cycles = width, height, period, cycles
        self.windows = {k: (float(v[0]), float(v[1])) for k, v in (windows or {}).items()}
        phi = np.linspace(0.0, 2 * math.pi, 4001)
        self.path = np.c_[width * np.sin(phi), height * np.sin(phi) * np.cos(phi)]
        # the polyline's pieces, for distance_to_path (judged every tick)
        self._start, self._piece = self.path[:-1], np.diff(self.path, axis=0)
        self._piece_sq = np.einsum("ij,ij->i", self._piece, self._piece)

    def desired(self, t: float) -> FloatArray:
        phi = 2 * math.pi * t / self.period
        return np.array([self.width * math.sin(phi),
                         self.height * math.sin(phi) * math.cos(phi)])

    def distance_to_path(self, point: FloatArray) -> float:
        """Shortest distance from ``point`` to the path (a polyline of 4000 pieces) [px]."""
        a, ab = self._start, self._piece
        s = np.clip(np.einsum("ij,ij->i", point - a, ab) / self._piece_sq, 0.0, 1.0)
        return float(np.min(np.hypot(*(a + s[:, None] * ab - point).T)))

    def reference(self, t: float) -> Reference:
        return self.goal(t, 0, self.desired(t))

    def judge(self, observation: Observation, reference: Reference, command: Command,
              truth: Mapping[str, FloatArray]) -> None:
        positions = self.true_targets()
        error = self.distance_to_path(positions[0]) if np.all(np.isfinite(positions[0])) \
            else math.nan
        self._out = {"true_targets": positions, "error": error,
                     "desired": self.desired(observation.t)}

    @property
    def finished(self) -> bool:
        return False

    def signals(self) -> tuple[Signal, ...]:
        return (*super().signals(),
                Signal("desired", "px", "the desired position now", (2,), ("x", "y")))

    def metrics(self, log: RunLog) -> dict[str, float]:
        t, error = log["t"], log["task.error"]
        out: dict[str, float] = {}
        spans = {f"cycle{k + 1}": (k * self.period, (k + 1) * self.period)
                 for k in range(self.cycles)}
        for name, (start, end) in {**spans, **self.windows}.items():
            inside = (t >= start) & (t < end)
            values = error[inside]
            out[f"rmse_{name}_px"] = float(np.sqrt(np.nanmean(values**2))) if values.size \
                else math.nan
            out[f"max_{name}_px"] = float(np.nanmax(values)) if values.size else math.nan
        return out

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        seen = log["task.true_targets"][:, 0]
        panels: list[tuple[str, Any]] = [("error [px]", [("distance to the path",
                                                           log["task.error"])])]
        if "truth.payload" in log:
            panels.append(("payload [g]", [("tip load", 1e3 * log["truth.payload"])]))
        return [xy_plot(directory / "infinity_path.png",
                        [("desired path", self.path[:, 0], self.path[:, 1]),
                         ("target (truth)", seen[:, 0], seen[:, 1])],
                        title="the target along the ∞ in the image", xlabel="x [px]",
                        ylabel="y [px]", equal=True),
                time_plot(directory / "infinity_error.png", log["t"], panels,
                          title="distance of the target to the path")]
