"""The ``kalman-tracking`` controller: calibrate hand and eye, then follow a moving target.

Phases (seed 002, sections 2-3):

1. **calibrate** — the end effector's lamp visits a ``grid`` of nodes; at each, at rest and
   with a fresh frame, the lamp's image position is recorded
   (:class:`~handeye_controllers.tracking.calibration.CalibrationTable`);
2. **validate** — a few random points are visited and mapped back, so the calibration error
   can be judged against the ground truth (by the task, from the log);
3. **track** — each frame the target's light is found (in a window around the predicted
   image position; the whole frame when lost), mapped to the workspace and fed to a Singer
   filter and, in parallel, to the constant-velocity and no-filter baselines; the Singer
   prediction over the reaction time RT is the planner's target, bounded by λ (eq. 5);
4. **load** (with ``load = true``, section 4) — while tracking, the magnet releases its
   object when the hand and the waggon matched within ``match_tolerance`` in
   ``match_frames`` consecutive images, the filtered acceleration is below
   ``max_acceleration`` and the object would land within ``match_tolerance`` of the
   waggon; ``reload_time`` later the magnet is switched on again for the next object.

With ``learn_reaction_time = true`` the first part of tracking learns RT by stochastic
optimisation (:mod:`~handeye_controllers.tracking.reaction_time`, section 3.2), each trial
the images after the target passed ``rt_detector`` when one is set; then, with
``velocity_scales``, reaching trials from random places choose λ
(:mod:`~handeye_controllers.tracking.velocity`, section 3.3); only then are objects dropped.

Uses only the ``Robot`` (position set-points x1, x2, φ) and ``Camera`` interfaces and the
vision pipeline.
"""

from __future__ import annotations

import functools
import math
from typing import Literal

import numpy as np

from handeye_controllers.tracking.calibration import CalibrationTable, grid_nodes
from handeye_controllers.tracking.planner import BoundedPlanner
from handeye_controllers.tracking.reaction_time import ReactionTimeSearch
from handeye_controllers.tracking.release import ReleaseRule
from handeye_controllers.tracking.singer import (
    ConstantVelocityTracker,
    RawTracker,
    SingerTracker,
)
from handeye_controllers.tracking.velocity import VelocityScaleSearch
from handeye_controllers.tracking.window import GaussianWindow
from handeye_controllers.vision import NOT_VISIBLE, Blob, FrameAfterRest, find_blob
from handeye_hal.arrays import FloatArray
from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError
from handeye_hal.types import (
    Command,
    CommandMode,
    Frame,
    JointCommand,
    JointState,
    Observation,
    Reference,
    RigDescription,
)

__all__ = ["KalmanTrackingController"]

CALIBRATE, VALIDATE, TRACK = 0, 1, 2


class KalmanTrackingController(Controller):
    """Hand-eye calibration, Singer-filter tracking and bounded pursuit of a moving light.

    Parameters
    ----------
    grid : tuple of int
        Calibration nodes (columns, rows); 16 × 8 in the paper.
    margin : float
        Distance of the outer nodes from the workspace border [m].
    validation_points : int
        Random points visited after calibration.
    sigma_m, beta : float
        Singer model: acceleration spread [m/s²] and manoeuvring rate [1/s].
    measurement_noise : float
        σw of a mapped position [m].
    cv_sigma_a : float or None
        White-noise acceleration of the constant-velocity baseline [m/s²]; None: σm.
    reaction_time : float
        RT: how far ahead of the last frame the target is predicted [s].
    velocity_scale : float
        λ of the planner.
    v_ref, a_ref : float
        The planner's bounds at λ = 1 [m/s, m/s²].
    gain_ref : float
        The planner's approach rate near the target at λ = 1 [1/s].
    target_channel, lamp_channel : int
        Colour channels of the target's light (red: 0) and the hand's lamp (blue: 2).
    search : "square" or "gaussian"
        The window around the expected image position: a square of half size ``window``,
        or the paper's Gaussian table of pixels (section 2.4), shaped after
        ``window_frames`` frames of tracking.
    window : int
        Half size of the square window [px].
    window_frames : int
        Frames whose prediction errors set the Gaussian table's spread.
    window_draws : int
        Pixel offsets drawn for the Gaussian table.
    load : bool
        Drop objects into the waggon while tracking (needs a gripper).
    match_tolerance : float
        Largest hand–waggon distance that counts as matched [m].
    match_frames : int
        Consecutive matched images before a release.
    max_acceleration : float
        Largest filtered waggon acceleration at a release [m/s²].
    reload_time : float
        Time from a release to switching the magnet on again [s].
    fall_time : float
        Time a released object takes to land in the waggon [s].
    learn_reaction_time : bool
        Learn RT while tracking, starting from ``reaction_time``; with ``velocity_scales``,
        again for each candidate λ before its trials (the RT depends on λ).
    rt_rounds, rt_images, rt_repeats : int
        Comparisons, images per trial and trials per RT of the search.
    rt_perturbation : float
        Standard deviation of the search's first perturbation [s] ...
    rt_shrink : float
        ... and its factor after each round, in (0, 1].
    rt_detector : (float, float) or None
        Where a light detector sees the train pass [m] (on the track's straight): each RT
        trial is then the ``rt_images`` images after a pass, so every trial sees the same
        stretch of track. None: trials are consecutive images anywhere on the loop.
    rt_detector_radius : float
        The target counts as passing the detector when its mapped position comes this
        close to it [m].
    velocity_scales : sequence of float
        Candidate λ to choose from by reaching trials; empty: keep ``velocity_scale``.
    lambda_trials : int
        Reaching trials per candidate λ.
    alpha : float
        Weight of the mean grasping time in J = α·T̄grasp + λ [1/s].
    grasp_tolerance : float
        Hand–target distance that counts as grasped [m] ...
    grasp_frames : int
        ... in this many consecutive images.
    trial_timeout : float
        Longest reaching trial [s].
    """

    requires = frozenset({"robot", "camera"})

    def __init__(self, rig: RigDescription, *, grid: tuple[int, int] = (16, 8),
                 margin: float = 0.1, validation_points: int = 20, sigma_m: float = 0.7,
                 beta: float = 1.0, measurement_noise: float = 0.003,
                 cv_sigma_a: float | None = None,
                 reaction_time: float = 0.2, velocity_scale: float = 1.0, v_ref: float = 0.8,
                 a_ref: float = 2.0, gain_ref: float = 6.0, target_channel: int = 0,
                 lamp_channel: int = 2,
                 search: Literal["square", "gaussian"] = "gaussian", window: int = 40,
                 window_frames: int = 50, window_draws: int = 600, load: bool = False,
                 match_tolerance: float = 0.01,
                 match_frames: int = 4, max_acceleration: float = 0.3,
                 reload_time: float = 1.0, fall_time: float = 0.1,
                 learn_reaction_time: bool = False,
                 rt_rounds: int = 20, rt_images: int = 30, rt_repeats: int = 4,
                 rt_perturbation: float = 0.05, rt_shrink: float = 1.0,
                 rt_detector: tuple[float, float] | None = None,
                 rt_detector_radius: float = 0.05, velocity_scales: tuple[float, ...] = (),
                 lambda_trials: int = 10, alpha: float = 1.0, grasp_tolerance: float = 0.01,
                 grasp_frames: int = 4, trial_timeout: float = 10.0) -> None:
        if load:
            self.requires = self.requires | {"gripper"}
        super().__init__(rig)
        if CommandMode.POSITION not in rig.command_modes or rig.n_joints < 2:
            raise ConfigError("needs a robot with position set-points for x1, x2 (, φ)")
        if min(grid) < 2:
            raise ConfigError(f"expected at least 2 × 2 nodes, got {list(grid)}", path="grid")
        for key, value in (("velocity_scale", velocity_scale), ("v_ref", v_ref),
                           ("a_ref", a_ref), ("gain_ref", gain_ref)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        if reaction_time < 0:
            raise ConfigError(f"must be >= 0 s, got {reaction_time}", path="reaction_time")
        assert rig.joint_limits is not None and rig.camera is not None
        low = rig.joint_limits.lower[:2] + margin
        high = rig.joint_limits.upper[:2] - margin
        self.nodes = grid_nodes(grid[0], grid[1], low, high)
        self.validation_count = validation_points
        self._low, self._high = low, high
        self.sigma_m, self.beta, self.noise = sigma_m, beta, measurement_noise
        self.cv_sigma_a = sigma_m if cv_sigma_a is None else cv_sigma_a
        try:  # the filters' own checks, at configuration time
            SingerTracker(1.0, sigma_m, beta, measurement_noise)
            ConstantVelocityTracker(1.0, self.cv_sigma_a, measurement_noise)
        except ValueError as exc:
            raise ConfigError(f"{exc}", path="sigma_m") from exc
        self.reaction_time = reaction_time
        self.scale, self.v_ref, self.a_ref = velocity_scale, v_ref, a_ref
        self.gain_ref = gain_ref
        self.target_channel, self.lamp_channel = target_channel, lamp_channel
        if window < 1 or window_frames < 2 or window_draws < 1:
            raise ConfigError(f"expected window >= 1 px, window_frames >= 2 and window_draws "
                              f">= 1, got {window}, {window_frames}, {window_draws}",
                              path="window")
        self.search, self.window = search, window
        self.window_frames, self.window_draws = window_frames, window_draws
        self.load = load
        self._new_release = functools.partial(
            ReleaseRule, tolerance=match_tolerance, frames=match_frames,
            max_acceleration=max_acceleration, reload_time=reload_time, fall_time=fall_time)
        try:
            self._new_release()
        except ValueError as exc:
            raise ConfigError(str(exc), path="match_tolerance") from exc
        if min(rt_rounds, rt_images, rt_repeats) < 1 or rt_perturbation <= 0 or not (
                0 < rt_shrink <= 1):
            raise ConfigError("expected rt_rounds, rt_images, rt_repeats >= 1, "
                              "rt_perturbation > 0 s and 0 < rt_shrink <= 1, got "
                              f"{rt_rounds}, {rt_images}, {rt_repeats}, {rt_perturbation}, "
                              f"{rt_shrink}", path="rt_rounds")
        self.rt_shrink = rt_shrink
        self.learn_reaction_time = learn_reaction_time
        try:
            if velocity_scales:
                VelocityScaleSearch(velocity_scales, trials=lambda_trials, alpha=alpha,
                                    timeout=trial_timeout)
        except ValueError as exc:
            raise ConfigError(f"{exc}, got velocity_scales={list(velocity_scales)}, "
                              f"lambda_trials={lambda_trials}, alpha={alpha}, "
                              f"trial_timeout={trial_timeout}", path="velocity_scales") from exc
        self.velocity_scales, self.lambda_trials = tuple(velocity_scales), lambda_trials
        self.alpha, self.trial_timeout = alpha, trial_timeout
        self.grasp_tolerance, self.grasp_frames = grasp_tolerance, grasp_frames
        self.rt_rounds, self.rt_images, self.rt_repeats = rt_rounds, rt_images, rt_repeats
        self.rt_perturbation = rt_perturbation
        if rt_detector_radius <= 0:
            raise ConfigError(f"must be > 0 m, got {rt_detector_radius}",
                              path="rt_detector_radius")
        self.rt_detector = None if rt_detector is None else np.array(rt_detector, dtype=float)
        self.rt_detector_radius = rt_detector_radius
        self.frame_period = rig.camera.frame_period
        self.reset(np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self.phase = CALIBRATE
        self._queue = list(self.nodes)
        self._validation = [rng.uniform(self._low, self._high) for _ in
                            range(self.validation_count)]
        self._pixels: list[FloatArray] = []
        self._positions: list[FloatArray] = []
        self._goal: FloatArray | None = None
        self._sent_at = -math.inf
        self._frames = FrameAfterRest()  # calibration and validation look only at rest
        self._sequence = -1
        self.table: CalibrationTable | None = None
        self.trackers: dict[str, SingerTracker | ConstantVelocityTracker | RawTracker] = {
            "singer": SingerTracker(self.frame_period, self.sigma_m, self.beta, self.noise),
            "cv": ConstantVelocityTracker(self.frame_period, self.cv_sigma_a, self.noise),
            "raw": RawTracker(),
        }
        self.planner: BoundedPlanner | None = None
        self._expected_pixel: FloatArray | None = None  # where the next frame shows it [px]
        self._gaussian: GaussianWindow | None = None
        self._surprises: list[FloatArray] = []  # measured − expected image positions [px]
        self._areas: list[float] = []
        self.release = self._new_release()
        self._tracked_frames = 0
        self.lambda_search = VelocityScaleSearch(
            self.velocity_scales, trials=self.lambda_trials, alpha=self.alpha,
            timeout=self.trial_timeout) if self.velocity_scales else None
        self._trial_start: float | None = None
        self._start_goal: FloatArray | None = None
        self._grasped = 0
        self.rt_search = self._rt_search(self.reaction_time) if self.learn_reaction_time \
            else None
        self._at_detector = False
        self._pass_images = 0  # images of the current detector pass still to score
        self.rt_table: dict[float, float] = {}  # λ -> learned RT [s]
        self._rt_for = self.scale  # the λ the running RT search is for
        self._diag = {k: math.nan for k in (
            "lamp_map_x", "lamp_map_y", "lamp_linear_x", "lamp_linear_y", "singer_est_x",
            "singer_est_y", "singer_pred_x", "singer_pred_y", "cv_est_x", "cv_est_y",
            "cv_pred_x", "cv_pred_y", "raw_x", "raw_y", "frame_t")}
        self._diag.update(phase=0.0, validating=0.0, visible=0.0,
                          reaction_time=self.reaction_time, releases=0.0, match_error=math.nan,
                          acceleration=math.nan, landing_error=math.nan,
                          pixels_examined=math.nan, window_sigma=math.nan,
                          velocity_scale=self.scale,
                          trial_end=0.0, trial_scale=math.nan, grasp_time=math.nan,
                          reaching=0.0, rt_scale=self.scale, rt_end=0.0, rt_learned=math.nan,
                          rt_pass=0.0)

    # -- phases ---------------------------------------------------------------------------
    def step(self, observation: Observation, reference: Reference) -> Command:
        assert observation.joints is not None and observation.frame is not None
        self._diag["validating"] = 0.0
        if self.phase in (CALIBRATE, VALIDATE):
            return self._visit(observation)
        return self._track(observation)

    def _visit(self, observation: Observation) -> Command:
        joints, frame = observation.joints, observation.frame
        assert joints is not None and frame is not None
        queue = self._queue if self.phase == CALIBRATE else self._validation
        if self._goal is None:
            if not queue:
                return self._next_phase(joints.q)
            self._goal = queue.pop(0)
            self._frames.expect_motion()
            return Command(joints=self._set_point(joints.q, self._goal))
        # a frame exposed while the arm still moved shows the lamp where it was then
        if not self._frames.take(joints, frame):
            return Command()
        lamp = find_blob(frame, channel=self.lamp_channel)
        if lamp.visible:
            pixel = np.array([lamp.x, lamp.y])
            if self.phase == CALIBRATE:
                self._pixels.append(pixel)
                self._positions.append(joints.q[:2].copy())
            elif self.table is not None:
                self._diag.update(validating=1.0)
                self._diag["lamp_map_x"], self._diag["lamp_map_y"] = self.table.to_workspace(pixel)
                self._diag["lamp_linear_x"], self._diag["lamp_linear_y"] = self.table.linear(pixel)
        self._goal = None
        return Command()

    def _next_phase(self, q: FloatArray) -> Command:
        if self.phase == CALIBRATE:
            self.table = CalibrationTable(np.array(self._pixels), np.array(self._positions))
            self.phase = VALIDATE
        else:
            self.phase = TRACK
            self.planner = self._planner(q[:2], self.scale)
            self._sequence = self._frames.sequence  # tracking starts with the next frame
        self._diag["phase"] = float(self.phase)
        return Command()

    def _track(self, observation: Observation) -> Command:
        joints, frame = observation.joints, observation.frame
        assert joints is not None and frame is not None and self.table is not None
        assert self.planner is not None
        if frame.sequence != self._sequence:
            self._sequence = frame.sequence
            light = self._find_target(frame)
            z = self.table.to_workspace(np.array([light.x, light.y])) if light.visible \
                else None
            self._diag["visible"] = float(light.visible)
            self._learn_reaction_time(joints.q[:2], z)
            reaction_time = self._reaction_time()
            self._diag["reaction_time"] = reaction_time
            for name, tracker in self.trackers.items():
                tracker.update(z)
                est, pred = tracker.estimate, tracker.predict(reaction_time)
                if name == "raw":
                    self._diag["raw_x"], self._diag["raw_y"] = est
                else:
                    self._diag[f"{name}_est_x"], self._diag[f"{name}_est_y"] = est
                    self._diag[f"{name}_pred_x"], self._diag[f"{name}_pred_y"] = pred
            self._diag["frame_t"] = frame.t
            singer = self.trackers["singer"]
            self._expected_pixel = self.table.to_image(singer.predict(self.frame_period)) \
                if np.all(np.isfinite(singer.estimate)) and z is not None else None
            error = self._match_error(joints.q[:2], joints.t - frame.t)
            if self.load and self._learned():
                self.release.count(error, self._diag["acceleration"],
                                   self._diag["visible"] > 0)
        else:
            error = None
        self._diag["trial_end"] = 0.0
        self._diag["reaching"] = 0.0
        self._relearn_reaction_time(joints.q)
        if self.lambda_search is not None and not self.lambda_search.done and (
                self.rt_search is None or self.rt_search.done):
            self._diag["reaching"] = 1.0
            command = self._lambda_trial(joints, error if self._diag["visible"] else None)
            if command is not None:
                return command
        target = np.array([self._diag["singer_pred_x"], self._diag["singer_pred_y"]])
        if not np.all(np.isfinite(target)):
            return Command()
        position = self.planner.step(target, self.rig.control_period)
        return Command(joints=self._set_point(joints.q, position),
                       gripper_active=self._magnet(joints) if self.load else None)

    def _find_target(self, frame: Frame) -> Blob:
        """The target's light: in the window around where it is expected, else anywhere.

        With ``search = "gaussian"`` the first ``window_frames`` frames use the square
        window and collect how far the measured positions fall from the expected ones;
        their spread, widened by the light's own size, then shapes the Gaussian table.
        """
        expected, light = self._expected_pixel, NOT_VISIBLE
        examined = frame.image.shape[0] * frame.image.shape[1]
        if expected is not None and self._gaussian is not None:
            light = self._gaussian.find(frame, expected, channel=self.target_channel)
            examined = self._gaussian.pixels
        elif expected is not None:
            light = find_blob(frame, channel=self.target_channel,
                              window=(float(expected[0]), float(expected[1]), self.window))
            examined = (2 * self.window) ** 2
        if not light.visible:  # lost, or nothing expected yet: search the whole frame
            light = find_blob(frame, channel=self.target_channel)
            examined += frame.image.shape[0] * frame.image.shape[1]
        self._diag["pixels_examined"] = float(examined)
        if self.search == "gaussian" and self._gaussian is None and light.visible and \
                expected is not None:
            self._surprises.append(np.array([light.x, light.y]) - expected)
            self._areas.append(light.area)
            if len(self._surprises) >= self.window_frames:
                spread = float(np.mean(np.square(self._surprises)))  # per axis [px²]
                sigma = math.sqrt(spread + float(np.mean(self._areas)) / math.pi)
                self._gaussian = GaussianWindow(sigma, self.window_draws, self._rng)
                self._diag["window_sigma"] = sigma
        return light

    def _reaction_time(self) -> float:
        if self.rt_search is None:
            return self.reaction_time
        if not self.rt_search.done:
            return self.rt_search.current
        return self.rt_table.get(self._diag["velocity_scale"], self.rt_search.best)

    def _relearn_reaction_time(self, q: FloatArray) -> None:
        """Between λ trials: learn the RT for the next candidate λ first (figure 8)."""
        search = self.lambda_search
        if (search is None or search.done or self.rt_search is None or not self.rt_search.done
                or search.current in self.rt_table or self._trial_start is not None
                or self._start_goal is not None):
            return
        scale = search.current
        self.planner = self._planner(q[:2], scale)
        self.rt_search = self._rt_search(self.rt_search.best)
        self._rt_for, self._tracked_frames = scale, 0
        self._diag.update(velocity_scale=scale, rt_scale=scale)

    def _rt_search(self, initial: float) -> ReactionTimeSearch:
        # passes start a lap after the RT changed: nothing to let settle
        settle = 0 if self.rt_detector is not None else 5
        return ReactionTimeSearch(initial, self._rng, perturbation=self.rt_perturbation,
                                  rounds=self.rt_rounds, images=self.rt_images,
                                  repeats=self.rt_repeats, settle=settle,
                                  shrink=self.rt_shrink)

    def _learn_reaction_time(self, hand: FloatArray, z: FloatArray | None) -> None:
        """Score the RT in use by the hand's distance from the target seen in this image.

        With a detector only the ``rt_images`` images after the target passed it count (one
        trial per pass); without, every image once the hand has caught up.
        """
        self._tracked_frames += 1
        self._diag.update(rt_end=0.0, rt_pass=0.0)
        search = self.rt_search
        passed = z is not None and self._detector_passed(z)
        if search is None or search.done:
            return
        if z is None:
            search.restart_trial()
            self._pass_images = 0
            return
        if self._tracked_frames <= search.images:  # the hand is still catching up
            return
        if self.rt_detector is not None:
            if passed:
                self._pass_images = search.images
            if self._pass_images == 0:
                return
            self._pass_images -= 1
            self._diag["rt_pass"] = 1.0
        search.record(float(np.linalg.norm(hand - z)))
        if search.done:
            self.rt_table[self._rt_for] = search.best
            self._diag.update(rt_end=1.0, rt_learned=search.best)

    def _detector_passed(self, z: FloatArray) -> bool:
        """The light detector: has the target just come within its radius?"""
        if self.rt_detector is None:
            return False
        distance = float(np.linalg.norm(z - self.rt_detector))
        entered = distance < self.rt_detector_radius and not self._at_detector
        if distance < self.rt_detector_radius:
            self._at_detector = True
        elif distance > 2 * self.rt_detector_radius:  # re-armed once well away
            self._at_detector = False
        return entered

    def _learned(self) -> bool:
        return all(search is None or search.done for search in (self.rt_search,
                                                                 self.lambda_search))

    def _match_error(self, hand: FloatArray, since_frame: float) -> float:
        """After a new frame: the hand's distance from where the target is now [m]."""
        singer = self.trackers["singer"]
        assert isinstance(singer, SingerTracker)
        error = float(np.linalg.norm(hand - singer.predict(since_frame)))
        self._diag.update(match_error=error,
                          acceleration=float(np.linalg.norm(singer.acceleration)))
        return error

    def _lambda_trial(self, joints: JointState, error: float | None) -> Command | None:
        """Reaching trials for λ: go to a random start, then track until grasped.

        Returns the command while repositioning, None while a trial tracks.
        """
        search = self.lambda_search
        assert search is not None
        if self._trial_start is None:
            if self._start_goal is None:
                self._start_goal = self._rng.uniform(self._low, self._high)
                self._sent_at = joints.t
                return Command(joints=self._set_point(joints.q, self._start_goal))
            if np.any(joints.dq) or joints.t - self._sent_at < 2 * self.rig.control_period:
                return Command()
            self._start_goal, self._trial_start, self._grasped = None, joints.t, 0
            self.planner = self._planner(joints.q[:2], search.current)
            self._diag["velocity_scale"] = search.current
            return None
        if error is not None:
            self._grasped = self._grasped + 1 if error < self.grasp_tolerance else 0
        elapsed = joints.t - self._trial_start
        if self._grasped >= self.grasp_frames or elapsed > search.timeout:
            grasped = self._grasped >= self.grasp_frames
            self._diag.update(trial_end=1.0, trial_scale=search.current,
                              grasp_time=elapsed if grasped else math.nan)
            search.record(elapsed if grasped else None)
            self._trial_start = None
            if search.done:
                self.planner = self._planner(joints.q[:2], search.best)
                self._diag["velocity_scale"] = search.best
        return None

    def _magnet(self, joints: JointState) -> bool:
        """The magnet's state (:class:`~handeye_controllers.tracking.release.ReleaseRule`)."""
        singer = self.trackers["singer"]
        since_frame = joints.t - self._diag["frame_t"]
        hold = self.release.magnet(joints.t, joints.q[:2], joints.dq[:2],
                                   lambda dt: singer.predict(since_frame + dt))
        self._diag.update(landing_error=self.release.landing_error,
                          releases=float(self.release.releases))
        return hold

    def _planner(self, position: FloatArray, scale: float) -> BoundedPlanner:
        return BoundedPlanner(position, scale=scale, v_ref=self.v_ref, a_ref=self.a_ref,
                              gain_ref=self.gain_ref)

    def _set_point(self, q: FloatArray, xy: FloatArray) -> JointCommand:
        limits = self.rig.joint_limits
        assert limits is not None
        values = q.copy()
        values[:2] = xy
        return JointCommand(CommandMode.POSITION, np.clip(values, limits.lower, limits.upper))

    def diagnostics(self) -> dict[str, float]:
        return dict(self._diag)
