"""What the kalman-tracking controller publishes each tick (``ctrl.<name>`` in the log).

Estimates and predictions are those of the newest frame and hold until the next one;
the ``*_end`` and ``validating`` flags are 1 only at the tick where that event happened.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from handeye_controllers.tracking.phases import PHASE_NAMES
from handeye_controllers.tracking.pursuit import TRACKERS
from handeye_hal.signals import Signal

if TYPE_CHECKING:
    from handeye_controllers.tracking.controller import KalmanTrackingController

__all__ = ["tracking_signals", "tracking_values"]

XY = ("x", "y")
_NAN2 = np.full(2, math.nan)


def tracking_signals() -> tuple[Signal, ...]:
    """The declarations."""
    out = [
        Signal("phase", "1", "what the controller does (see Phase)", levels=PHASE_NAMES),
        Signal("validating", "1", "1 when a validation point was measured at this tick"),
        Signal("lamp_map", "m", "the lamp's position from the calibration table, at a "
               "validation point (NaN otherwise)", (2,), XY),
        Signal("lamp_linear", "m", "the same from a single affine map", (2,), XY),
    ]
    for name, what in (("singer", "Singer filter"), ("cv", "constant-velocity filter"),
                       ("raw", "no filter")):
        out += [Signal(f"{name}_est", "m", f"target position estimated by the {what}",
                       (2,), XY),
                Signal(f"{name}_pred", "m", f"target position predicted over RT by the {what}",
                       (2,), XY)]
    out += [
        Signal("reaction_time", "s", "RT in use"),
        Signal("velocity_scale", "1", "λ in use"),
        Signal("match_error", "m", "hand's distance from where the target is now"),
        Signal("acceleration", "m/s^2", "magnitude of the Singer filter's acceleration"),
        Signal("releases", "1", "objects dropped so far"),
        Signal("landing_error", "m", "predicted landing point's distance from the waggon "
               "at the last release check"),
        Signal("rt_scale", "1", "the λ the latest RT search is for (NaN: none)"),
        Signal("rt_pass", "1", "1 while the newest frame counts in a detector pass"),
        Signal("rt_end", "1", "1 when an RT search ended at this tick"),
        Signal("rt_learned", "s", "the RT that search found (NaN at other ticks)"),
        Signal("trial_end", "1", "1 when a λ reaching trial ended at this tick"),
        Signal("trial_scale", "1", "λ of that trial (NaN at other ticks)"),
        Signal("grasp_time", "s", "its grasping time (NaN: missed, or other ticks)"),
    ]
    return tuple(out)


def tracking_values(c: KalmanTrackingController) -> dict[str, Any]:
    """This tick's values (the controller's state; nothing here is read back)."""
    pursuit = c.pursuit
    estimate = c.validation_estimate
    values: dict[str, Any] = {
        "phase": float(PHASE_NAMES.index(c.phase.value)),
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
    for name in TRACKERS:
        values[f"{name}_est"] = pursuit.estimates[name] if pursuit else _NAN2
        values[f"{name}_pred"] = pursuit.predictions[name] if pursuit else _NAN2
    ended = c.trials.ended if c.trials is not None else None
    values.update(trial_end=float(ended is not None),
                  trial_scale=ended[0] if ended else math.nan,
                  grasp_time=ended[1] if ended else math.nan)
    return values
