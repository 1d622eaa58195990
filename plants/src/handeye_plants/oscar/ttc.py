"""``oscar-time-to-contact``: trials of landing the eye-in-hand camera on an object at a
desired time to contact (thesis 5.5.5).

Each trial: an object of random size at a random place in reach, a random start above it,
the arm set moving with random joint velocities and accelerations; for ``lead_in`` ticks
the controller only watches (its interpolator fills); then the approach of τd ticks (drawn
from ``ticks``), with the time left to contact in the reference; at τ = 0 the task records
the distance ‖d‖ and velocity ‖ḋ‖ between camera and object (ground truth). A trial that
ends farther than ``retry_distance`` is repeated from the same start, up to ``retries``
times (the controller explores more on each repeat, 5.5.6).

Reference: ``target = [τ [s] (NaN outside the approach), attempt, trial]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.description import RigDescription
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.plant import Plant
from handeye_hal.runlog import RunLog
from handeye_hal.scene import PlacesObject, PlacesRobot, require_adjustable, require_scene
from handeye_hal.signals import Signal
from handeye_hal.task import Task
from handeye_hal.types import Command, Observation, Reference
from handeye_hal.units import Meters, Unit
from handeye_plants.oscar.kinematics import inverse_kinematics
from handeye_plants.oscar.ttc_scoring import APPROACH, CONTACT, WATCH, ttc_metrics, ttc_plots

__all__ = ["TimeToContactTask"]

class TimeToContactTask(Task):
    """Landing trials (OSCAR plant only).

    Parameters
    ----------
    trials : int
        Trials; the task ends after the last (repeats not counted).
    ticks : tuple of int
        (shortest, longest) desired time to contact τd [ticks, the control period].
    lead_in : int
        Ticks the arm moves on its random accelerations before the approach.
    radius : tuple of float
        (smallest, largest) radius of the disc [m].
    reach : tuple of float
        (nearest, farthest) horizontal distance of the object from the base axis [m].
    sweep : float
        Largest angle of the object from the x axis [rad].
    start_offset : float
        Largest horizontal distance of the start from above the object [m]; at most a
        fifth of the start's height, so that the object is in view.
    start_heights : tuple of float
        (lowest, highest) start height of the camera above the table [m].
    start_speed : float
        Largest initial joint speed [rad/s].
    start_acceleration : float
        Largest random joint acceleration of the lead-in [rad/s²].
    retries : int
        Repeats of a failed trial.
    retry_distance : float
        A trial ending farther than this is failed [m] (thesis: 10 cm).
    last : int
        Trials at the end the metrics take the median over.
    """

    requires = frozenset({"robot", "camera"})
    plant = "oscar"
    conformance = MappingProxyType({"perception": {"object": {"name": "blob"}},
                                    "parameters": {"trials": 2, "ticks": [5, 8]},
                                    "period": 0.04, "duration": 1.5})

    def __init__(self, *, trials: int = 200,
                 ticks: tuple[int, int] = (10, 40), lead_in: int = 10,
                 radius: Annotated[tuple[float, float], Unit("m")] = (0.004, 0.008),
                 reach: Annotated[tuple[float, float], Unit("m")] = (0.65, 0.85),
                 sweep: float = 0.4, start_offset: Meters = 0.02,
                 start_heights: Annotated[tuple[float, float], Unit("m")] = (0.12, 0.3),
                 start_speed: float = 0.05, start_acceleration: float = 0.2,
                 retries: int = 3, retry_distance: Meters = 0.10, last: int = 20) -> None:
        if trials < 1 or last < 1 or retries < 0:
            raise ConfigError("trials and last must be >= 1, retries >= 0")
        if not 1 <= ticks[0] <= ticks[1]:
            raise ConfigError(f"expected 1 <= shortest <= longest, got {ticks}", path="ticks")
        if lead_in < 3:
            raise ConfigError(f"must be >= 3 ticks (the interpolator's quadratic), got "
                              f"{lead_in}", path="lead_in")
        for key, pair in (("radius", radius), ("reach", reach),
                          ("start_heights", start_heights)):
            if not 0 < pair[0] <= pair[1]:
                raise ConfigError(f"expected 0 < low <= high, got {pair}", path=key)
        self.trials, self.ticks, self.lead_in = trials, (int(ticks[0]), int(ticks[1])), lead_in
        self.radius, self.reach, self.sweep = radius, reach, sweep
        self.start_offset, self.start_heights = start_offset, start_heights
        self.start_speed, self.start_acceleration = start_speed, start_acceleration
        self.retries, self.retry_distance, self.last = retries, retry_distance, last

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        super().reset(rig, rng, plant, perception)
        scene = require_scene("oscar-time-to-contact", plant, PlacesObject, PlacesRobot)
        require_adjustable("oscar-time-to-contact", plant, "object_radius")
        self._plant, self._rng = scene, rng
        self._period = rig.control_period
        self._trial, self._attempt = -1, 0
        self._due, self._over, self._retry = True, False, False
        self._start: dict[str, Any] = {}
        self._phase, self._tick = WATCH, 0
        self._tau = 0
        self._position: FloatArray | None = None
        self._distance = math.nan
        self._final = (math.nan, math.nan)

    # -- directing --------------------------------------------------------------------------
    def _draw_start(self) -> dict[str, Any]:
        rng = self._rng
        for _ in range(100):  # redraw the rare start out of reach
            rho, phi = rng.uniform(*self.reach), rng.uniform(-self.sweep, self.sweep)
            target = np.array([rho * math.cos(phi), rho * math.sin(phi)])
            height = rng.uniform(*self.start_heights)
            # in view: at most a fifth of the height aside (the image's half-width is 0.37 h)
            offset = min(self.start_offset, 0.2 * height)
            start = np.r_[target + rng.uniform(-offset, offset, 2), height]
            try:
                inverse_kinematics(np.r_[target, 0.0])
                q = inverse_kinematics(start)
            except ValueError:
                continue
            return {"object": target, "radius": float(rng.uniform(*self.radius)), "q": q,
                    "dq": rng.uniform(-self.start_speed, self.start_speed, 3),
                    "ddq": rng.uniform(-self.start_acceleration, self.start_acceleration, 3),
                    "tau": int(rng.integers(self.ticks[0], self.ticks[1] + 1))}
        raise ConfigError("no start in reach after 100 draws; check reach and start_heights")

    def direct(self, t: float) -> None:
        """Set up the next trial (or the repeat of a failed one) when one is due."""
        if not self._due:
            return
        self._due = False
        self._attempt = self._attempt + 1 if self._retry else 0
        if not self._retry:
            self._trial += 1
            self._start = self._draw_start()
        start, plant = self._start, self._plant
        plant.place_object(*start["object"])
        plant.adjust("object_radius", start["radius"])
        plant.place_robot(start["q"], start["dq"], start["ddq"])
        self._tau = start["tau"]
        self._phase, self._tick = WATCH, 0
        self._position = None

    def reference_fields(self) -> tuple[Signal, ...]:
        return (Signal("remaining", "s", "time left until the wanted contact while "
                       "approaching (NaN while only watching)"),
                Signal("trial", "1", "index of the trial: a new value starts an episode"),
                Signal("attempt", "1", "repeat of the trial (0: the first): a new value "
                       "starts an episode"))

    def reference(self, t: float) -> Reference:
        remaining = (self._tau - (self._tick - self.lead_in)) * self._period \
            if self._phase == APPROACH else math.nan
        return Reference(t=t, fields={"remaining": remaining, "trial": float(self._trial),
                                      "attempt": float(self._attempt)})

    # -- judging ----------------------------------------------------------------------------
    def judge(self, observation: Observation, reference: Reference, command: Command,
              truth: Mapping[str, FloatArray]) -> None:
        if self._over:
            return
        position = truth["tool_position"] - truth["object_position"]
        self._distance = float(np.linalg.norm(position))
        velocity = math.nan if self._position is None else \
            float(np.linalg.norm(position - self._position)) / self._period
        self._position = position
        self._final = (math.nan, math.nan)
        if self._phase == CONTACT:
            self._phase = WATCH
        self._tick += 1
        if self._phase == WATCH and self._tick == self.lead_in:
            self._phase = APPROACH
        elif self._phase == APPROACH and self._tick == self.lead_in + self._tau + 1:
            self._phase = CONTACT  # this tick's truth is the state at τ = 0
            self._final = (self._distance, velocity)
            self._retry = self._distance > self.retry_distance and \
                self._attempt < self.retries
            self._over = not self._retry and self._trial + 1 >= self.trials
            self._due = not self._over

    @property
    def finished(self) -> bool:
        return self._over

    reward_description = "−‖camera − object‖ [m] at each trial's τ = 0, else 0 (truth)"

    def reward(self, observation: Observation, reference: Reference,
               truth: Mapping[str, FloatArray]) -> float:
        return -self._final[0] if self._phase == CONTACT else 0.0

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("trial", "1", "index of the trial"),
                Signal("attempt", "1", "repeat of the trial (0: the first)"),
                Signal("phase", "1", "0 watching, 1 approaching, 2 the tick of τ = 0"),
                Signal("tau", "1", "the trial's desired time to contact τd [ticks]"),
                Signal("distance", "m", "‖camera − object‖ now (truth)"),
                Signal("final_distance", "m", "‖d‖ at τ = 0 (NaN at other ticks)"),
                Signal("final_velocity", "m/s", "‖ḋ‖ over the last tick before τ = 0 "
                       "(NaN at other ticks)"))

    def diagnostics(self) -> dict[str, Any]:
        return {"trial": float(self._trial), "attempt": float(self._attempt),
                "phase": float(self._phase), "tau": float(self._tau),
                "distance": self._distance, "final_distance": self._final[0],
                "final_velocity": self._final[1]}

    # -- scoring ----------------------------------------------------------------------------
    def metrics(self, log: RunLog) -> dict[str, float]:
        return ttc_metrics(log, self.last, float(log["t"][1] - log["t"][0])
                           if len(log["t"]) > 1 else 0.04)

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        return ttc_plots(log, directory)
