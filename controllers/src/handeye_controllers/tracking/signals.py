"""What the kalman-tracking controller publishes each tick (``ctrl.<name>`` in the log):
the core's target-tracking signal family (:data:`handeye_hal.signal_families.TARGET_TRACKING`,
which the ``train-tracking`` task judges) and a few signals of its own.

Estimates and predictions are those of the newest frame and hold until the next one;
the ``*_end`` and ``validating`` flags are 1 only at the tick where that event happened.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from handeye_controllers.tracking.phases import PHASE_NAMES, Phase
from handeye_controllers.tracking.pursuit import TRACKERS
from handeye_hal.signal_families import TARGET_TRACKING
from handeye_hal.signals import Signal

if TYPE_CHECKING:
    from handeye_controllers.tracking.controller import KalmanTrackingController

__all__ = ["OWN", "TRACKING_PHASES", "tracking_signals", "tracking_values"]

_NAN2 = np.full(2, math.nan)


OWN = (
    Signal("phase", "1", "what the controller does (see Phase)", levels=PHASE_NAMES),
    Signal("match_error", "m", "hand's distance from where the target is now"),
    Signal("acceleration", "m/s^2", "magnitude of the Singer filter's acceleration"),
    Signal("releases", "1", "objects dropped so far"),
    Signal("landing_error", "m", "predicted landing point's distance from the waggon at the "
           "last release check"),
)
"""What only this controller publishes; the rest is the target-tracking family."""

TRACKING_PHASES = (Phase.LEARN_RT, Phase.CHOOSE_LAMBDA, Phase.TRACK, Phase.LOAD)
"""The phases in which the controller pursues the target (all after validation)."""


def tracking_signals() -> tuple[Signal, ...]:
    """The declarations: every member of the target-tracking family (the Singer filter's
    estimate and prediction as ``estimate``/``prediction``, the constant-velocity and raw
    baselines beside), then the controller's own."""
    return TARGET_TRACKING.members + OWN


def tracking_values(c: KalmanTrackingController) -> dict[str, Any]:
    """This tick's values (the controller's state; nothing here is read back)."""
    pursuit = c.pursuit
    estimate = c.validation_estimate
    values: dict[str, Any] = {
        "phase": float(PHASE_NAMES.index(c.phase.value)),
        "tracking": float(c.phase in TRACKING_PHASES),
        "reaching": float(c.phase is Phase.CHOOSE_LAMBDA),
        "validating": float(estimate is not None),
        "lamp_map": estimate[0] if estimate else _NAN2,
        "lamp_linear": estimate[1] if estimate else _NAN2,
        "reaction_time": c.reaction_time, "velocity_scale": c.velocity_scale,
        "match_error": pursuit.match_error if pursuit else math.nan,
        "acceleration": pursuit.acceleration if pursuit else math.nan,
        "releases": float(c.release.releases) if c.release else 0.0,
        "landing_error": c.release.landing_error if c.release else math.nan,
        "rt_scale": c.rt_scale,
        "rt_pass": float(c.rt_trials.scored) if c.rt_trials else 0.0,
        "rt_end": float(c.rt_learned_now is not None),
        "rt_learned": math.nan if c.rt_learned_now is None else c.rt_learned_now,
    }
    for name in TRACKERS:  # the Singer filter steers; the others are baselines
        est, pred = ("estimate", "prediction") if name == "singer" else \
            (f"{name}_est", f"{name}_pred")
        values[est] = pursuit.estimates[name] if pursuit else _NAN2
        values[pred] = pursuit.predictions[name] if pursuit else _NAN2
    ended = c.trials.ended if c.trials is not None else None
    values.update(trial_end=float(ended is not None),
                  trial_scale=ended[0] if ended else math.nan,
                  grasp_time=ended[1] if ended else math.nan)
    return values
