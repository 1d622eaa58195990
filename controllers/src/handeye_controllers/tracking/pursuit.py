"""What every tracking phase shares: the calibration table, the filters and the planner.

Each new frame, the target's image position (from the perception stage) is mapped to the
workspace through the calibration table and fed to the Singer filter and, in parallel,
to the constant-velocity and no-filter baselines (seed 002, section 3.1); the Singer
prediction over the reaction time RT is the planner's target, bounded by λ (eq. 5). The
Singer prediction one frame ahead, mapped back into the image, is where the target's
perceiver should look next (:attr:`Pursuit.expected`).
"""

from __future__ import annotations

import math

import numpy as np

from handeye_controllers.camera_input import Seen
from handeye_controllers.tracking.calibration import CalibrationTable
from handeye_controllers.tracking.parameters import Filters
from handeye_controllers.tracking.parameters import Pursuit as PursuitParameters
from handeye_controllers.tracking.planner import BoundedPlanner
from handeye_controllers.tracking.singer import (
    ConstantVelocityTracker,
    RawTracker,
    SingerTracker,
)
from handeye_hal.arrays import FloatArray

__all__ = ["TRACKERS", "Pursuit"]

TRACKERS = ("singer", "cv", "raw")
"""The Singer filter and its two baselines, by name."""


class Pursuit:
    """Filters and planner of the tracking phases.

    Parameters
    ----------
    table : CalibrationTable
    parameters : Pursuit parameters
    filters : Filters
    frame_period : float
        [s]
    hand : ndarray, shape (2,)
        Where the hand is when tracking starts [m].
    """

    def __init__(self, table: CalibrationTable, parameters: PursuitParameters,
                 filters: Filters, frame_period: float, hand: FloatArray) -> None:
        self.table = table
        self.parameters = parameters
        self.frame_period = frame_period
        cv_sigma = filters.sigma_m if filters.cv_sigma_a is None else filters.cv_sigma_a
        self.singer = SingerTracker(frame_period, filters.sigma_m, filters.beta,
                                    filters.measurement_noise)
        self.trackers: dict[str, SingerTracker | ConstantVelocityTracker | RawTracker] = {
            "singer": self.singer,
            "cv": ConstantVelocityTracker(frame_period, cv_sigma, filters.measurement_noise),
            "raw": RawTracker(),
        }
        self.reaction_time = parameters.reaction_time
        """RT in use [s]."""
        self.velocity_scale = parameters.velocity_scale
        """λ in use."""
        self.planner = self._planner(hand, self.velocity_scale)
        nan2 = np.full(2, math.nan)
        self.estimates = {name: nan2 for name in TRACKERS}
        self.predictions = {name: nan2 for name in TRACKERS}
        self.visible = False
        self.frame_t = math.nan
        self.expected: FloatArray | None = None
        """Where the target should appear in the next frame [px from the image centre]."""
        self.match_error = math.nan
        self.acceleration = math.nan

    def _planner(self, hand: FloatArray, scale: float) -> BoundedPlanner:
        p = self.parameters
        return BoundedPlanner(hand, scale=scale, v_ref=p.v_ref, a_ref=p.a_ref,
                              gain_ref=p.gain_ref)

    def restart(self, hand: FloatArray, scale: float) -> None:
        """A new planner from ``hand`` [m] with λ = ``scale`` (a new trial, a new λ)."""
        self.planner = self._planner(hand, scale)
        self.velocity_scale = scale

    def measure(self, seen: Seen) -> FloatArray | None:
        """The target's workspace position [m] from what the perceiver saw, or None."""
        self.visible = seen.visible
        if not seen.visible:
            return None
        return self.table.to_workspace(np.array([seen.x, seen.y]))

    def update(self, z: FloatArray | None, frame_t: float, hand: FloatArray,
               since_frame: float) -> float:
        """Feed one frame's measurement ``z`` (None: not seen) to the filters.

        Returns the hand's distance from where the target is now [m] (``since_frame``
        seconds after the exposure).
        """
        for name, tracker in self.trackers.items():
            tracker.update(z)
            self.estimates[name] = tracker.estimate
            self.predictions[name] = tracker.predict(self.reaction_time)
        self.frame_t = frame_t
        singer = self.singer
        self.expected = self.table.to_image(singer.predict(self.frame_period)) \
            if np.all(np.isfinite(singer.estimate)) and z is not None else None
        self.match_error = float(np.linalg.norm(hand - singer.predict(since_frame)))
        self.acceleration = float(np.linalg.norm(singer.acceleration))
        return self.match_error

    def waggon_at(self, now: float, delay: float) -> FloatArray:
        """Where the target will be ``delay`` seconds after ``now`` [m]."""
        return self.singer.predict(now - self.frame_t + delay)

    def next_position(self, control_period: float) -> FloatArray | None:
        """The planner's next hand position toward the prediction over RT, or None
        before the target was seen."""
        target = self.predictions["singer"]
        if not np.all(np.isfinite(target)):
            return None
        return self.planner.step(target, control_period)
