"""Task ``train-tracking``: hand-eye calibration, then tracking the waggon (seed 002).

The task lets the controller work (it gives no reference) and judges it from the log
against the ground truth, through the core's target-tracking signal family
(:data:`~handeye_hal.signal_families.TARGET_TRACKING`), so any controller that publishes it
can be judged: the calibration error of the grid table and of a single linear map at the
validation points (the paper: 2 mm and 47 mm), the estimation and prediction errors of the
controller's filter (``estimation_rmse_m``, ``prediction_rmse_m``; kalman-tracking's Singer
filter) and of the baselines where published (suffixes ``_cv``, ``_raw``;
``estimation_ratio_cv`` is the paper's "about 7× larger" for the second-order model), and
how far the hand stays from the waggon.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from handeye_hal.arrays import FloatArray
from handeye_hal.plotting import time_plot
from handeye_hal.runlog import RunLog
from handeye_hal.signal_families import TARGET_TRACKING
from handeye_hal.task import Task
from handeye_hal.types import Observation, Reference
from handeye_hal.units import Seconds

__all__ = ["TrainTrackingTask"]


class TrainTrackingTask(Task):
    """Judge calibration and tracking from the log (plant ``train-scene``).

    Judges the controller's target-tracking signals (``judges``; kalman-tracking publishes
    them) and reads the features of the target's perceiver (label ``target``).

    Parameters
    ----------
    settle : float
        Tracking time ignored at its start, while the filters converge [s].
    target : str
        Label of the perceiver of the target's light.
    """

    requires = frozenset({"robot", "camera"})
    plant = "train-scene"
    conformance = MappingProxyType({"perception": {"target": {"name": "blob", "channel": 0},
                                                   "lamp": {"name": "blob", "channel": 2}},
                                    "period": 0.04})
    judges = TARGET_TRACKING

    def __init__(self, *, settle: Seconds = 3.0, target: str = "target") -> None:
        self.settle = settle
        self.target = target

    reward_description = "−‖hand − waggon‖ in the plane [m] (truth)"

    def reward(self, observation: Observation, reference: Reference,
               truth: Mapping[str, FloatArray]) -> float:
        return -float(np.linalg.norm(truth["end_effector"] - truth["train"]))

    def reference(self, t: float) -> Reference:
        return Reference(t=t)

    def metrics(self, log: RunLog) -> dict[str, float]:
        out: dict[str, float] = {}
        hand = log["truth.end_effector"]
        if "ctrl.validating" in log:  # the hand-eye calibration, checked
            valid = log["ctrl.validating"] > 0
            for key, name in (("calibration_error_mm", "lamp_map"),
                              ("linear_calibration_error_mm", "lamp_linear")):
                mapped = log[f"ctrl.{name}"]
                out[key] = float(1e3 * np.mean(np.linalg.norm(
                    mapped[valid] - hand[valid], axis=1))) if valid.any() else math.nan
        t = log["t"]
        tracking = _tracking(log)
        if not tracking.any():
            return out
        start = t[tracking][0] + self.settle
        frame_t = log["frame.t"]
        new = tracking & (t >= start) & np.r_[True, np.diff(frame_t) != 0]
        rt = log["ctrl.reaction_time"][new]  # RT in use at each frame (it may be learned)
        train = log["truth.train"]

        def truth_at(times: FloatArray) -> FloatArray:
            return np.column_stack([np.interp(times, t, train[:, 0]),
                                    np.interp(times, t, train[:, 1])])

        seen = truth_at(frame_t[new])
        out["reaction_time_s"] = float(log["ctrl.reaction_time"][-1])
        ahead_ok = frame_t[new] + rt <= t[-1]
        ahead = truth_at(frame_t[new] + rt)
        out["estimation_rmse_m"] = _rms(log["ctrl.estimate"][new] - seen)
        out["prediction_rmse_m"] = _rms((log["ctrl.prediction"][new] - ahead)[ahead_ok])
        for name in ("cv", "raw"):  # the baselines, and how much worse they are
            if f"ctrl.{name}_est" not in log:
                continue
            est, pred = log[f"ctrl.{name}_est"][new], log[f"ctrl.{name}_pred"][new]
            out[f"estimation_rmse_m_{name}"] = _rms(est - seen)
            out[f"prediction_rmse_m_{name}"] = _rms((pred - ahead)[ahead_ok])
            out[f"estimation_ratio_{name}"] = out[f"estimation_rmse_m_{name}"] / out[
                "estimation_rmse_m"]
        examined = f"features.{self.target}.pixels_examined"
        if examined in log:  # the cost of finding the light per frame
            out["pixels_examined_mean"] = float(np.nanmean(log[examined][new]))
            sigma = log[f"features.{self.target}.window_sigma"]
            if np.any(np.isfinite(sigma)):
                out["window_sigma_px"] = float(np.nanmax(sigma))
        # not the reaching trials for λ, which start far away
        in_track = tracking & (t >= start)
        if "ctrl.reaching" in log:
            in_track = in_track & (log["ctrl.reaching"] == 0)
        out["tracking_error_m"] = _rms(hand[in_track] - train[in_track])
        out.update(_lambda_trials(log))
        out.update(_loading_by_speed(log))
        if "truth.drops" in log and log["truth.drops"][-1] > 0:
            drops, hits = log["truth.drops"][-1], log["truth.drops_in"][-1]
            out.update(drops=float(drops), drops_in=float(hits),
                       load_success_rate=float(hits / drops))
        return out

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        if not np.any(_tracking(log)):
            return []
        tracking = _tracking(log)
        t = log["t"][tracking]
        train, hand = log["truth.train"][tracking], log["truth.end_effector"][tracking]
        est, pred = log["ctrl.estimate"][tracking], log["ctrl.prediction"][tracking]
        tracking_plot = time_plot(directory / "tracking.png", t, [
            (f"{axis} [m]", [("real", train[:, k]), ("estimated", est[:, k]),
                             ("predicted over RT", pred[:, k]), ("hand", hand[:, k])])
            for k, axis in enumerate("xy")] + [
            ("reaction time [s]", [("RT in use", log["ctrl.reaction_time"][tracking])])],
            title="tracking the waggon (cf. seed 002, figure 4)")
        return [tracking_plot, *_rt_plot(log, directory), *_loading_plot(log, directory)]


def _tracking(log: RunLog) -> NDArray[np.bool_]:
    """Ticks in which the controller pursues the waggon."""
    return log["ctrl.tracking"] > 0


def _rt_plot(log: RunLog, directory: Path) -> list[Path]:
    """Each detector pass of the RT search: the RT tried and the hand's mean distance."""
    if "ctrl.rt_pass" not in log or not np.any(log["ctrl.rt_pass"] > 0):
        return []
    scored = log["ctrl.rt_pass"] > 0
    index = np.flatnonzero(scored)
    passes = np.split(index, np.flatnonzero(np.diff(index) > 1) + 1)
    hand, train = log["truth.end_effector"], log["truth.train"]
    rt = np.array([log["ctrl.reaction_time"][p[0]] for p in passes])
    distance = np.array([np.mean(np.linalg.norm(hand[p] - train[p], axis=1)) for p in passes])
    return [time_plot(directory / "reaction-time.png", np.arange(1.0, len(passes) + 1), [
        ("RT [s]", [("RT of the pass", rt)]),
        ("hand–waggon [m]", [("mean distance over the pass", distance)])],
        title="learning the reaction time in detector passes (cf. seed 002, 3.2)",
        xlabel="pass")]


def _loading_plot(log: RunLog, directory: Path) -> list[Path]:
    """Objects dropped and landed in the waggon against time, with the train's speed."""
    if "truth.drops" not in log or log["truth.drops"][-1] == 0:
        return []
    tracking = _tracking(log)  # after calibration
    hand, train = log["truth.end_effector"], log["truth.train"]
    distance = np.linalg.norm(hand - train, axis=1)
    return [time_plot(directory / "loading.png", log["t"][tracking], [
        ("objects", [("dropped", log["truth.drops"][tracking]),
                     ("in the waggon", log["truth.drops_in"][tracking])]),
        ("speed [m/s]", [("train's top speed", log["truth.top_speed"][tracking])]),
        ("hand–waggon [m]", [("distance", distance[tracking])])],
        title="loading the moving waggon (cf. seed 002, section 4)")]


def _lambda_trials(log: RunLog) -> dict[str, float]:
    """RT learned for each λ, mean grasping time and misses of each λ tried, the λ chosen."""
    out: dict[str, float] = {}
    if "ctrl.rt_end" in log:
        ends = log["ctrl.rt_end"] > 0
        for scale, rt in zip(log["ctrl.rt_scale"][ends], log["ctrl.rt_learned"][ends],
                             strict=True):
            out[f"rt_s_at_lambda_{scale:g}"] = float(rt)
    if "ctrl.trial_end" not in log or not np.any(log["ctrl.trial_end"] > 0):
        return out
    ends = log["ctrl.trial_end"] > 0
    scales, times = log["ctrl.trial_scale"][ends], log["ctrl.grasp_time"][ends]
    out["lambda_opt"] = chosen = float(log["ctrl.velocity_scale"][-1])
    for scale in np.unique(scales):
        mine = times[scales == scale]
        mean = float(np.nanmean(mine)) if np.isfinite(mine).any() else math.nan
        out[f"grasp_time_s_lambda_{scale:g}"] = mean
        out[f"misses_lambda_{scale:g}"] = float(np.sum(~np.isfinite(mine)))
        if scale == chosen:
            out["mean_grasp_time_s"] = mean
    return out


def _loading_by_speed(log: RunLog) -> dict[str, float]:
    """Share of the objects that landed in the waggon at each top speed of the train."""
    if "truth.top_speed" not in log or "truth.drops" not in log:
        return {}
    speed, drops, hits = log["truth.top_speed"], log["truth.drops"], log["truth.drops_in"]
    if len(np.unique(speed)) < 2:
        return {}
    out: dict[str, float] = {}
    changes = np.r_[0, np.flatnonzero(np.diff(speed)) + 1, len(speed)]
    for start, stop in itertools.pairwise(changes):
        n = drops[stop - 1] - (drops[start - 1] if start else 0.0)
        k = hits[stop - 1] - (hits[start - 1] if start else 0.0)
        if n > 0:
            key = f"{speed[start]:g}"
            out[f"drops_at_speed_{key}"] = out.get(f"drops_at_speed_{key}", 0.0) + float(n)
            out[f"drops_in_at_speed_{key}"] = out.get(f"drops_in_at_speed_{key}", 0.0) + float(k)
    for key in [k.removeprefix("drops_at_speed_") for k in out if k.startswith("drops_at")]:
        out[f"load_success_rate_at_{key}"] = (out[f"drops_in_at_speed_{key}"]
                                              / out[f"drops_at_speed_{key}"])
    return out


def _rms(errors: FloatArray) -> float:
    if errors.size == 0:
        return math.nan
    return float(np.sqrt(np.mean(np.sum(np.square(errors), axis=1))))
