"""The ``kalman-tracking`` controller: calibrate hand and eye, then follow a moving target.

Seed 002, sections 2-4, as a state machine (:mod:`~handeye_controllers.tracking.phases`):
the hand's lamp visits a grid of nodes to build the calibration table, then random points
to judge it; tracking maps the target's light (a perceiver labelled ``target``) to the
workspace and pursues the Singer filter's prediction over the reaction time
(:mod:`~handeye_controllers.tracking.pursuit`). Optionally it first learns RT
(``reaction_time_learning``), chooses λ by reaching trials (``lambda_search``), and drops
objects into the waggon (``loading``) once everything is learned.

Uses only the ``Robot`` (position set-points x1, x2, φ), the ``Camera``'s features from
two blob perceivers (``target``: the waggon's red bulb; ``lamp``: the hand's blue lamp)
and, when loading, the ``Gripper``. The target's perceiver attends: the controller tells
it where the next frame will show the light (seed 002, section 2.4).
"""

from __future__ import annotations

import functools
import math
from types import MappingProxyType
from typing import Any

import numpy as np

from handeye_controllers.camera_input import BLOB_FEATURES, Seen
from handeye_controllers.tracking.calibration import grid_nodes
from handeye_controllers.tracking.parameters import (
    Calibration,
    Filters,
    LambdaSearch,
    Loading,
    Pursuit,
    ReactionTimeLearning,
)
from handeye_controllers.tracking.phases import (
    Calibrating,
    LambdaTrials,
    LightDetector,
    Phase,
    Pursuing,
    ReactionTimeTrials,
    Validating,
    Visits,
)
from handeye_controllers.tracking.pursuit import Pursuit as PursuitState
from handeye_controllers.tracking.release import ReleaseRule
from handeye_controllers.tracking.signals import tracking_signals, tracking_values
from handeye_hal.arrays import FloatArray
from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError, unobserved
from handeye_hal.signal_families import TARGET_TRACKING
from handeye_hal.signals import Signal
from handeye_hal.types import (
    Attention,
    Command,
    CommandMode,
    JointCommand,
    JointState,
    Observation,
    Reference,
    RigDescription,
)

__all__ = ["KalmanTrackingController"]


class KalmanTrackingController(Controller):
    """Hand-eye calibration, Singer-filter tracking and bounded pursuit of a moving light.

    Parameters (each a table of ``[controller]``; see
    :mod:`~handeye_controllers.tracking.parameters`)
    ----------
    calibration : Calibration
    filters : Filters
    pursuit : Pursuit
    loading : Loading or None
        Drop objects into the waggon while tracking (needs a gripper).
    reaction_time_learning : ReactionTimeLearning or None
        Learn RT while tracking, starting from ``pursuit.reaction_time``; with
        ``lambda_search``, again for each candidate λ before its trials.
    lambda_search : LambdaSearch or None
        Choose λ by reaching trials from random places.
    target, lamp : str
        Labels of the blob perceivers of the target's light and of the hand's lamp.
    """

    requires = frozenset({"robot", "camera"})
    publishes = (TARGET_TRACKING,)
    conformance = MappingProxyType({
        "perception": {"target": {"name": "blob"}, "lamp": {"name": "blob"}},
        # a small grid near the middle, where the fake camera sees the lamp
        "parameters": {"calibration": {"grid": [2, 2], "margin": 1.2,
                                       "validation_points": 1}}})

    def __init__(self, rig: RigDescription, *, calibration: Calibration = Calibration(),
                 filters: Filters = Filters(), pursuit: Pursuit = Pursuit(),
                 loading: Loading | None = None,
                 reaction_time_learning: ReactionTimeLearning | None = None,
                 lambda_search: LambdaSearch | None = None, target: str = "target",
                 lamp: str = "lamp") -> None:
        if loading is not None:
            self.requires = self.requires | {"gripper"}
        super().__init__(rig)
        if CommandMode.POSITION not in rig.command_modes or rig.n_joints < 2:
            raise ConfigError("needs a robot with position set-points for x1, x2 (, φ)")
        rig.require_features("kalman-tracking", target, BLOB_FEATURES)
        rig.require_features("kalman-tracking", lamp, BLOB_FEATURES)
        if rig.joint_limits is None:
            raise ConfigError("the rig describes no joint limits")
        if rig.camera is None:
            raise ConfigError("the rig describes no camera")
        self.calibration, self.filters, self.pursuit_parameters = calibration, filters, pursuit
        self.loading, self.rt_learning = loading, reaction_time_learning
        self.lambda_search = lambda_search
        self.target, self.lamp = target, lamp
        self._low = rig.joint_limits.lower[:2] + calibration.margin
        self._high = rig.joint_limits.upper[:2] - calibration.margin
        self.nodes = grid_nodes(*calibration.grid, self._low, self._high)
        self.frame_period = rig.camera.frame_period
        self._new_release = functools.partial(
            ReleaseRule, tolerance=loading.match_tolerance, frames=loading.match_frames,
            max_acceleration=loading.max_acceleration, reload_time=loading.reload_time,
            fall_time=loading.fall_time) if loading is not None else None

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self.state: Calibrating | Validating | Pursuing = Calibrating(Visits(list(self.nodes)))
        self._validation = [rng.uniform(self._low, self._high)
                            for _ in range(self.calibration.validation_points)]
        self.release = self._new_release() if self._new_release else None
        self.detector = LightDetector(self.rt_learning.detector,
                                      self.rt_learning.detector_radius) \
            if self.rt_learning is not None and self.rt_learning.detector is not None else None
        self.trials = LambdaTrials(self.lambda_search, self._low, self._high, rng,
                                   self.rig.control_period) if self.lambda_search else None
        self._sequence = -1
        # what happened at this tick only (published, never read back)
        self.validation_estimate: tuple[FloatArray, FloatArray] | None = None
        self.rt_learned_now: float | None = None  # an RT search ended

    # -- the state machine ----------------------------------------------------------------
    def step(self, observation: Observation, reference: Reference) -> Command:
        if observation.joints is None:
            raise unobserved("joint state", "robot")
        if observation.frame is None:
            raise unobserved("camera frame", "camera")
        self.validation_estimate, self.rt_learned_now = None, None
        if self.trials is not None:
            self.trials.ended = None
        state = self.state
        if not isinstance(state, Pursuing):
            return self._visit(state, observation)
        command = self._track(state, observation, observation.joints)
        if state.pursuit.expected is None:
            return command
        attention = {self.target: Attention(state.pursuit.expected)}
        return Command(joints=command.joints, gripper_active=command.gripper_active,
                       attention=attention)

    def _visit(self, state: Calibrating | Validating, observation: Observation) -> Command:
        joints, frame = observation.joints, observation.frame
        if joints is None:
            raise unobserved("joint state", "robot")
        if frame is None:
            raise unobserved("camera frame", "camera")
        goal = state.visits.next_goal()
        if goal is not None:
            return Command(joints=self._set_point(joints.q, goal))
        if state.visits.done:
            self._end_visits(state, joints)
            return Command()
        pixel = state.visits.measured(joints, frame, Seen.of(observation.features[self.lamp]))
        if pixel is not None:
            if isinstance(state, Calibrating):
                state.pixels.append(pixel)
                state.positions.append(joints.q[:2].copy())
            else:
                self.validation_estimate = (state.table.to_workspace(pixel),
                                            state.table.linear(pixel))
        return Command()

    def _end_visits(self, state: Calibrating | Validating, joints: JointState) -> None:
        if isinstance(state, Calibrating):
            self.state = Validating(Visits(self._validation), state.table())
            return
        pursuing = Pursuing(PursuitState(state.table, self.pursuit_parameters, self.filters,
                                         self.frame_period, joints.q[:2]), Phase.TRACK)
        self.state = pursuing
        self._sequence = state.visits.frames.sequence  # tracking starts with the next frame
        if self.rt_learning is not None:
            self._learn_rt(pursuing, self.rt_learning, pursuing.pursuit.velocity_scale,
                           self.pursuit_parameters.reaction_time)
        else:
            self._after_learning(pursuing)

    def _learn_rt(self, pursuing: Pursuing, parameters: ReactionTimeLearning, scale: float,
                  initial: float) -> None:
        pursuing.rt_trials = ReactionTimeTrials.start(initial, scale, parameters, self._rng)
        pursuing.phase = Phase.LEARN_RT

    def _after_learning(self, pursuing: Pursuing) -> None:
        """RT (if learned) is known for the λ in use: choose λ next, or work."""
        if self.trials is not None and not self.trials.search.done:
            pursuing.phase = Phase.CHOOSE_LAMBDA
        else:
            pursuing.phase = Phase.LOAD if self.loading is not None else Phase.TRACK

    def _reaction_time(self, pursuing: Pursuing) -> float:
        """The RT in use: the one being tried, the one learned for the λ in use, or fixed."""
        if pursuing.rt_trials is None:
            return self.pursuit_parameters.reaction_time
        search = pursuing.rt_trials.search
        if not search.done:
            return search.current
        return pursuing.rt_table.get(pursuing.pursuit.velocity_scale, search.best)

    def _track(self, pursuing: Pursuing, observation: Observation,
               joints: JointState) -> Command:
        pursuit, frame = pursuing.pursuit, observation.frame
        if frame is None:
            raise unobserved("camera frame", "camera")
        error = None
        if frame.sequence != self._sequence:
            self._sequence = frame.sequence
            error = self._new_frame(pursuing, observation, joints)
        if pursuing.phase is Phase.CHOOSE_LAMBDA and self.trials is not None:
            command = self._choose_lambda(pursuing, self.trials, joints,
                                          error if pursuit.visible else None)
            if command is not None:
                return command
        position = pursuit.next_position(self.rig.control_period)
        if position is None:
            return Command()
        return Command(joints=self._set_point(joints.q, position),
                       gripper_active=self._magnet(joints, pursuit))

    def _new_frame(self, pursuing: Pursuing, observation: Observation,
                   joints: JointState) -> float:
        if observation.frame is None:
            raise unobserved("camera frame", "camera")
        pursuit, hand = pursuing.pursuit, joints.q[:2]
        z = pursuit.measure(Seen.of(observation.features[self.target]))
        passed = z is not None and self.detector is not None and self.detector.passed(z)
        if pursuing.rt_trials is not None:
            pursuing.rt_trials.scored = False
        trials = pursuing.learning_rt
        if trials is not None:
            trials.frame(hand, z, passed)
            if trials.search.done:
                pursuing.rt_table[trials.scale] = self.rt_learned_now = trials.search.best
                self._after_learning(pursuing)
        pursuit.reaction_time = self._reaction_time(pursuing)
        error = pursuit.update(z, observation.frame.t, hand, joints.t - observation.frame.t)
        if pursuing.phase is Phase.LOAD and self.release is not None:
            self.release.count(error, pursuit.acceleration, pursuit.visible)
        return error

    def _choose_lambda(self, pursuing: Pursuing, trials: LambdaTrials, joints: JointState,
                       error: float | None) -> Command | None:
        """Reaching trials; between them, the RT of a new λ is learned first."""
        search, pursuit = trials.search, pursuing.pursuit
        if pursuing.rt_trials is not None and self.rt_learning is not None and \
                trials.between_trials and search.current not in pursuing.rt_table:
            pursuit.restart(joints.q[:2], search.current)
            self._learn_rt(pursuing, self.rt_learning, search.current,
                           pursuing.rt_trials.search.best)
            return None
        action = trials.step(joints, error, pursuit)
        if isinstance(action, np.ndarray):  # to the trial's random start
            return Command(joints=self._set_point(joints.q, action))
        if action == "wait":
            return Command()
        if search.done:
            pursuit.restart(joints.q[:2], search.best)
            self._after_learning(pursuing)
        return None

    def _magnet(self, joints: JointState, pursuit: PursuitState) -> bool | None:
        """The magnet's state (:class:`~handeye_controllers.tracking.release.ReleaseRule`)."""
        if self.release is None:
            return None
        return self.release.magnet(joints.t, joints.q[:2], joints.dq[:2],
                                   functools.partial(pursuit.waggon_at, joints.t))

    def _set_point(self, q: FloatArray, xy: FloatArray) -> JointCommand:
        limits = self.rig.joint_limits
        if limits is None:
            raise ConfigError("the rig describes no joint limits")
        values = q.copy()
        values[:2] = xy
        return JointCommand(CommandMode.POSITION, np.clip(values, limits.lower, limits.upper))

    # -- what it publishes ----------------------------------------------------------------
    def signals(self) -> tuple[Signal, ...]:
        return tracking_signals()

    def diagnostics(self) -> dict[str, Any]:
        return tracking_values(self)

    @property
    def phase(self) -> Phase:
        """What the controller does now."""
        return self.state.phase

    @property
    def pursuit(self) -> PursuitState | None:
        """The pursuit of the target (None while calibrating and validating)."""
        return self.state.pursuit if isinstance(self.state, Pursuing) else None

    @property
    def rt_trials(self) -> ReactionTimeTrials | None:
        """The latest reaction-time trials (None before or without RT learning)."""
        return self.state.rt_trials if isinstance(self.state, Pursuing) else None

    @property
    def velocity_scale(self) -> float:
        """λ in use."""
        pursuit = self.pursuit
        return pursuit.velocity_scale if pursuit else self.pursuit_parameters.velocity_scale

    @property
    def reaction_time(self) -> float:
        """RT in use [s]."""
        pursuit = self.pursuit
        return pursuit.reaction_time if pursuit else self.pursuit_parameters.reaction_time

    @property
    def rt_scale(self) -> float:
        """The λ the latest RT search is for."""
        trials = self.rt_trials
        return trials.scale if trials else math.nan
