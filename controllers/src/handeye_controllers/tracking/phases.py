"""The kalman-tracking controller's phases, one small object each (seed 002).

::

    CALIBRATE ──> VALIDATE ──> LEARN_RT ──> CHOOSE_LAMBDA ──> TRACK or LOAD
                       │          ^    │         │  ^
                       │          │    └─────────┼──┘ (the RT of each new λ is learned
                       └──────────┴──────────────┘     between its trials)

The controller is always in one of three states, each owning what it needs:
:class:`Calibrating` (``CALIBRATE``: the lamp's visits of the grid and what they measured),
:class:`Validating` (``VALIDATE``: the table, the validation visits) and :class:`Pursuing`
(every later phase: the pursuit of the target, the reaction-time trials). ``CALIBRATE``
and ``VALIDATE`` visit points with the hand's lamp (:class:`Visits`); ``LEARN_RT`` scores
the reaction time in use while tracking (:class:`ReactionTimeTrials`); ``CHOOSE_LAMBDA``
runs reaching trials from random places (:class:`LambdaTrials`); ``TRACK`` follows the
waggon, ``LOAD`` also drops objects into it. Phases that are not configured are skipped.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np

from handeye_controllers.camera_input import FrameAfterRest, Seen
from handeye_controllers.tracking.calibration import CalibrationTable
from handeye_controllers.tracking.parameters import LambdaSearch, ReactionTimeLearning
from handeye_controllers.tracking.pursuit import Pursuit
from handeye_controllers.tracking.reaction_time import ReactionTimeSearch
from handeye_controllers.tracking.velocity import VelocityScaleSearch
from handeye_hal.arrays import FloatArray
from handeye_hal.types import Frame, JointState

__all__ = ["Calibrating", "LambdaTrials", "LightDetector", "Phase", "Pursuing",
           "ReactionTimeTrials", "Validating", "Visits"]


class Phase(enum.Enum):
    """What the controller is doing; recorded as ``ctrl.phase`` by these names."""

    CALIBRATE = "calibrate"
    VALIDATE = "validate"
    LEARN_RT = "learn-reaction-time"
    CHOOSE_LAMBDA = "choose-lambda"
    TRACK = "track"
    LOAD = "load"


PHASE_NAMES = tuple(p.value for p in Phase)
"""The levels of the ``phase`` signal, in the order of its values."""


class Visits:
    """The hand's lamp visits ``points`` [m] one by one; at each, once the arm is at rest
    and a frame exposed since has come, the lamp's image position is taken."""

    def __init__(self, points: list[FloatArray]) -> None:
        self._queue = list(points)
        self._goal: FloatArray | None = None
        self.frames = FrameAfterRest()

    @property
    def done(self) -> bool:
        return self._goal is None and not self._queue

    def next_goal(self) -> FloatArray | None:
        """The next point to send the hand to, when the last one was measured."""
        if self._goal is not None or not self._queue:
            return None
        self._goal = self._queue.pop(0)
        self.frames.expect_motion()
        return self._goal

    def measured(self, joints: JointState, frame: Frame, lamp: Seen) -> FloatArray | None:
        """At the current point: the lamp's pixel (2,) once seen at rest, else None (also
        when the lamp is not visible, which skips the point)."""
        if self._goal is None or not self.frames.take(joints, frame):
            return None
        self._goal = None
        return np.array([lamp.x, lamp.y]) if lamp.visible else None


@dataclass
class Calibrating:
    """``CALIBRATE``: the lamp visits the grid's nodes; each node seen pairs the lamp's
    pixel (2,) with the hand's position (2,) [m]."""

    visits: Visits
    pixels: list[FloatArray] = field(default_factory=list)
    positions: list[FloatArray] = field(default_factory=list)
    phase: ClassVar[Phase] = Phase.CALIBRATE

    def table(self) -> CalibrationTable:
        return CalibrationTable(np.array(self.pixels), np.array(self.positions))


@dataclass
class Validating:
    """``VALIDATE``: the lamp visits random points, each mapped through the new table."""

    visits: Visits
    table: CalibrationTable
    phase: ClassVar[Phase] = Phase.VALIDATE


@dataclass
class Pursuing:
    """Every phase after validation (``LEARN_RT``, ``CHOOSE_LAMBDA``, ``TRACK``,
    ``LOAD``): the pursuit of the target exists; ``rt_trials`` are the reaction-time
    trials of the λ in ``rt_trials.scale`` (None when RT is not learned) and ``rt_table``
    the RT learned for each λ [s]."""

    pursuit: Pursuit
    phase: Phase
    rt_trials: ReactionTimeTrials | None = None
    rt_table: dict[float, float] = field(default_factory=dict)

    @property
    def learning_rt(self) -> ReactionTimeTrials | None:
        """The trials under way in ``LEARN_RT`` (None in the other phases)."""
        return self.rt_trials if self.phase is Phase.LEARN_RT else None


class LightDetector:
    """A light detector beside the track: has the target just come within ``radius``?"""

    def __init__(self, position: tuple[float, float], radius: float) -> None:
        self.position = np.array(position, dtype=float)
        self.radius = radius
        self._near = False

    def passed(self, z: FloatArray) -> bool:
        distance = float(np.linalg.norm(z - self.position))
        entered = distance < self.radius and not self._near
        if distance < self.radius:
            self._near = True
        elif distance > 2 * self.radius:  # re-armed once well away
            self._near = False
        return entered


class ReactionTimeTrials:
    """Scores the RT in use by the hand's distance from the target in each image.

    With a detector only the ``images`` images after the target passed it count (one trial
    per pass); without, every image once the hand has caught up with the target.
    """

    def __init__(self, search: ReactionTimeSearch, scale: float, with_detector: bool) -> None:
        self.search = search
        self.scale = scale  # the λ this RT is for
        self._with_detector = with_detector
        self._frames = 0
        self._pass_images = 0
        self.scored = False  # this frame counted in a trial

    def frame(self, hand: FloatArray, z: FloatArray | None, passed: bool) -> None:
        """One new frame: ``z`` the target's measured position [m] or None."""
        self._frames += 1
        self.scored = False
        search = self.search
        if search.done:
            return
        if z is None:
            search.restart_trial()
            self._pass_images = 0
            return
        if self._frames <= search.images:  # the hand is still catching up
            return
        if self._with_detector:
            if passed:
                self._pass_images = search.images
            if self._pass_images == 0:
                return
            self._pass_images -= 1
            self.scored = True
        search.record(float(np.linalg.norm(hand - z)))

    @classmethod
    def start(cls, initial: float, scale: float, parameters: ReactionTimeLearning,
              rng: np.random.Generator) -> ReactionTimeTrials:
        # passes start a lap after the RT changed: nothing to let settle
        with_detector = parameters.detector is not None
        search = ReactionTimeSearch(initial, rng, perturbation=parameters.perturbation,
                                    rounds=parameters.rounds, images=parameters.images,
                                    repeats=parameters.repeats,
                                    settle=0 if with_detector else 5, shrink=parameters.shrink)
        return cls(search, scale, with_detector)


class LambdaTrials:
    """Reaching trials for λ: go to a random start, then track until grasped."""

    def __init__(self, parameters: LambdaSearch, low: FloatArray, high: FloatArray,
                 rng: np.random.Generator, control_period: float) -> None:
        self.parameters = parameters
        self.search = VelocityScaleSearch(parameters.scales, trials=parameters.trials,
                                          alpha=parameters.alpha, timeout=parameters.timeout)
        self._low, self._high, self._rng = low, high, rng
        self._control_period = control_period
        self._start: FloatArray | None = None  # the random start the hand is sent to
        self._sent_at = -math.inf
        self.running_since: float | None = None
        self._grasped = 0
        self.ended: tuple[float, float] | None = None  # (λ, grasp time or NaN) this tick

    @property
    def between_trials(self) -> bool:
        return self.running_since is None and self._start is None

    def step(self, joints: JointState, error: float | None, pursuit: Pursuit
             ) -> FloatArray | Literal["wait", "track"]:
        """What to do this tick: a random start (2,) [m] to send the hand to, ``"wait"``
        while it gets there, or ``"track"`` to pursue.

        ``error`` is the hand's distance from the target after a new frame [m], else None.
        """
        self.ended = None
        search = self.search
        if self.running_since is None:
            if self._start is None:
                self._start = self._rng.uniform(self._low, self._high)
                self._sent_at = joints.t
                return self._start
            if np.any(joints.dq) or joints.t - self._sent_at < 2 * self._control_period:
                return "wait"
            self._start, self.running_since, self._grasped = None, joints.t, 0
            pursuit.restart(joints.q[:2], search.current)
            return "track"
        if error is not None:
            self._grasped = self._grasped + 1 if error < self.parameters.grasp_tolerance else 0
        elapsed = joints.t - self.running_since
        if self._grasped >= self.parameters.grasp_frames or elapsed > search.timeout:
            grasped = self._grasped >= self.parameters.grasp_frames
            self.ended = (search.current, elapsed if grasped else math.nan)
            search.record(elapsed if grasped else None)
            self.running_since = None
        return "track"
