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
from handeye_controllers.tracking.calibration import CalibrationTable, grid_nodes
from handeye_controllers.tracking.parameters import (
    Calibration,
    Filters,
    LambdaSearch,
    Loading,
    Pursuit,
    ReactionTimeLearning,
)
from handeye_controllers.tracking.phases import (
    LambdaTrials,
    LightDetector,
    Phase,
    ReactionTimeTrials,
    Visits,
)
from handeye_controllers.tracking.pursuit import Pursuit as PursuitState
from handeye_controllers.tracking.release import ReleaseRule
from handeye_controllers.tracking.signals import tracking_signals, tracking_values
from handeye_hal.arrays import FloatArray
from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError, UsageError, unobserved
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
        self.phase = Phase.CALIBRATE

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self.phase = Phase.CALIBRATE
        self.visits = Visits(list(self.nodes))
        self._validation = [rng.uniform(self._low, self._high)
                            for _ in range(self.calibration.validation_points)]
        self._pixels: list[FloatArray] = []
        self._positions: list[FloatArray] = []
        self.table: CalibrationTable | None = None
        self.pursuit: PursuitState | None = None
        self.validation_estimate: tuple[FloatArray, FloatArray] | None = None
        self.release = self._new_release() if self._new_release else None
        self.detector = LightDetector(self.rt_learning.detector,
                                      self.rt_learning.detector_radius) \
            if self.rt_learning is not None and self.rt_learning.detector is not None else None
        self.rt_trials: ReactionTimeTrials | None = None
        self.rt_table: dict[float, float] = {}  # λ -> learned RT [s]
        self.trials = LambdaTrials(self.lambda_search, self._low, self._high, rng,
                                   self.rig.control_period) if self.lambda_search else None
        self._sequence = -1
        self.rt_learned_now: float | None = None  # an RT search ended at this tick

    # -- the state machine ----------------------------------------------------------------
    def step(self, observation: Observation, reference: Reference) -> Command:
        if observation.joints is None:
            raise unobserved("joint state", "robot")
        if observation.frame is None:
            raise unobserved("camera frame", "camera")
        self.validation_estimate, self.rt_learned_now = None, None
        if self.trials is not None:
            self.trials.ended = None
        if self.phase in (Phase.CALIBRATE, Phase.VALIDATE):
            return self._visit(observation)
        joints = observation.joints
        command = self._track(observation, joints)
        pursuit = self.pursuit
        if pursuit is None:
            raise UsageError("kalman-tracking tracks without a pursuit state (a bug of its "
                             "phases)")
        if pursuit.expected is None:
            return command
        attention = {self.target: Attention(pursuit.expected)}
        return Command(joints=command.joints, gripper_active=command.gripper_active,
                       attention=attention)

    def _visit(self, observation: Observation) -> Command:
        joints, frame = observation.joints, observation.frame
        if joints is None:
            raise unobserved("joint state", "robot")
        if frame is None:
            raise unobserved("camera frame", "camera")
        goal = self.visits.next_goal()
        if goal is not None:
            return Command(joints=self._set_point(joints.q, goal))
        if self.visits.done:
            return self._end_visits(joints)
        pixel = self.visits.measured(joints, frame,
                                     Seen.of(observation.features[self.lamp]))
        if pixel is not None:
            if self.phase is Phase.CALIBRATE:
                self._pixels.append(pixel)
                self._positions.append(joints.q[:2].copy())
            elif self.table is not None:
                self.validation_estimate = (self.table.to_workspace(pixel),
                                            self.table.linear(pixel))
        return Command()

    def _end_visits(self, joints: JointState) -> Command:
        if self.phase is Phase.CALIBRATE:
            self.table = CalibrationTable(np.array(self._pixels), np.array(self._positions))
            self.phase = Phase.VALIDATE
            self.visits = Visits(self._validation)
            return Command()
        if self.table is None:
            raise UsageError("kalman-tracking has no hand-eye table after its visits (a bug of "
                             "its phases)")
        self.pursuit = PursuitState(self.table, self.pursuit_parameters, self.filters,
                                    self.frame_period, joints.q[:2])
        self._sequence = self.visits.frames.sequence  # tracking starts with the next frame
        if self.rt_learning is not None:
            self._learn_rt(self.pursuit.velocity_scale, self.pursuit_parameters.reaction_time)
        else:
            self._after_learning()
        return Command()

    def _learn_rt(self, scale: float, initial: float) -> None:
        if self.rt_learning is None:
            raise UsageError("kalman-tracking learns the reaction time without its learner (a "
                             "bug of its phases)")
        self.rt_trials = ReactionTimeTrials.start(initial, scale, self.rt_learning, self._rng)
        self.phase = Phase.LEARN_RT

    def _after_learning(self) -> None:
        """RT (if learned) is known for the λ in use: choose λ next, or work."""
        if self.trials is not None and not self.trials.search.done:
            self.phase = Phase.CHOOSE_LAMBDA
        else:
            self.phase = Phase.LOAD if self.loading is not None else Phase.TRACK

    def _reaction_time(self, pursuit: PursuitState) -> float:
        """The RT in use: the one being tried, the one learned for the λ in use, or fixed."""
        if self.rt_trials is None:
            return self.pursuit_parameters.reaction_time
        search = self.rt_trials.search
        if not search.done:
            return search.current
        return self.rt_table.get(pursuit.velocity_scale, search.best)

    def _track(self, observation: Observation, joints: JointState) -> Command:
        pursuit, frame = self.pursuit, observation.frame
        if pursuit is None:
            raise UsageError("kalman-tracking tracks without a pursuit state (a bug of its "
                             "phases)")
        if frame is None:
            raise unobserved("camera frame", "camera")
        error = None
        if frame.sequence != self._sequence:
            self._sequence = frame.sequence
            error = self._new_frame(observation, joints, pursuit)
        if self.phase is Phase.CHOOSE_LAMBDA:
            command = self._choose_lambda(joints, error if pursuit.visible else None, pursuit)
            if command is not None:
                return command
        position = pursuit.next_position(self.rig.control_period)
        if position is None:
            return Command()
        return Command(joints=self._set_point(joints.q, position),
                       gripper_active=self._magnet(joints, pursuit))

    def _new_frame(self, observation: Observation, joints: JointState,
                   pursuit: PursuitState) -> float:
        if observation.frame is None:
            raise unobserved("camera frame", "camera")
        hand = joints.q[:2]
        z = pursuit.measure(Seen.of(observation.features[self.target]))
        passed = z is not None and self.detector is not None and self.detector.passed(z)
        if self.rt_trials is not None:
            self.rt_trials.scored = False
        if self.phase is Phase.LEARN_RT:
            trials = self.rt_trials
            if trials is None:
                raise UsageError("kalman-tracking is in a trial phase without its trials (a bug of "
                             "its phases)")
            trials.frame(hand, z, passed)
            if trials.search.done:
                self.rt_table[trials.scale] = self.rt_learned_now = trials.search.best
                self._after_learning()
        pursuit.reaction_time = self._reaction_time(pursuit)
        error = pursuit.update(z, observation.frame.t, hand, joints.t - observation.frame.t)
        if self.phase is Phase.LOAD and self.release is not None:
            self.release.count(error, pursuit.acceleration, pursuit.visible)
        return error

    def _choose_lambda(self, joints: JointState, error: float | None,
                       pursuit: PursuitState) -> Command | None:
        """Reaching trials; between them, the RT of a new λ is learned first."""
        trials = self.trials
        if trials is None:
            raise UsageError("kalman-tracking is in a trial phase without its trials (a bug of "
                             "its phases)")
        search = trials.search
        if self.rt_trials is not None and trials.between_trials and \
                search.current not in self.rt_table:
            pursuit.restart(joints.q[:2], search.current)
            self._learn_rt(search.current, self.rt_trials.search.best)
            return None
        action, start = trials.step(joints, error, pursuit)
        if action == "move":
            if start is None:
                raise UsageError("a reaching trial moved without a start (a bug of its phases)")
            return Command(joints=self._set_point(joints.q, start))
        if action == "wait":
            return Command()
        if search.done:
            pursuit.restart(joints.q[:2], search.best)
            self._after_learning()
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
    def velocity_scale(self) -> float:
        """λ in use."""
        return self.pursuit.velocity_scale if self.pursuit else \
            self.pursuit_parameters.velocity_scale

    @property
    def reaction_time(self) -> float:
        """RT in use [s]."""
        return self.pursuit.reaction_time if self.pursuit else \
            self.pursuit_parameters.reaction_time

    @property
    def rt_scale(self) -> float:
        """The λ the latest RT search is for."""
        return self.rt_trials.scale if self.rt_trials else math.nan
