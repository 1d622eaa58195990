"""Signal families: a task judges what any controller publishing the family declares; a
controller that does not publish it, or declares it otherwise, is refused at build time."""

from __future__ import annotations

import numpy as np
import pytest

from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.products import task_view
from handeye_hal.runlog import RunLog
from handeye_hal.signal_families import TARGET_TRACKING, SignalFamily
from handeye_hal.signals import Signal, qualified
from handeye_hal.testing import session_on
from handeye_hal.types import Command
from handeye_plants.scene import TrainScenePlant
from handeye_plants.scene.task import TrainTrackingTask


class Still(Controller):
    """Sends nothing; publishes no family, or the target-tracking family's required members
    with another unit for the estimate."""

    def __init__(self, rig, *, family=False):
        super().__init__(rig)
        if family:
            self.publishes = (TARGET_TRACKING,)
        self._family = family

    def reset(self, rng):
        pass

    def step(self, observation, reference):
        return Command()

    def signals(self):
        if not self._family:
            return ()
        return tuple(Signal(s.name, "px", s.description, s.shape, s.labels)
                     if s.name == "estimate" else s for s in TARGET_TRACKING.required)


@pytest.mark.parametrize("family, message", [
    (False, r"task TrainTrackingTask judges the target-tracking signals \(where a tracking "
            r"controller .*\), but controller Still does not publish them \(it publishes: "
            r"none\); choose a controller that does"),
    (True, r"controller Still declares 'estimate' as \[px\] of shape \(2,\); the "
           r"target-tracking family has it as \[m\]")])
def test_a_controller_that_does_not_publish_the_judged_family_is_refused(family, message):
    plant = TrainScenePlant()
    try:
        with pytest.raises(ConfigError, match=message):
            session_on(plant, lambda rig: Still(rig, family=family), TrainTrackingTask(),
                       perception=Perception({}))
    finally:
        plant.close()


def test_a_member_declared_otherwise_is_refused():
    family = SignalFamily("demo", "a test", (Signal("estimate", "m", "", (2,), ("x", "y")),),
                          (Signal("rate", "m/s", ""),))
    with pytest.raises(ConfigError, match="declares no estimate"):
        family.check("controller X", [Signal("rate", "m/s", "")])
    with pytest.raises(ConfigError, match=r"'estimate' as \[px\] of shape \(2,\); the demo "
                                          r"family has it as \[m\]"):
        family.check("controller X", [Signal("estimate", "px", "", (2,), ("x", "y"))])
    with pytest.raises(ConfigError, match="'rate' as"):  # an optional one, if declared
        family.check("controller X", [Signal("estimate", "m", "", (2,), ("x", "y")),
                                      Signal("rate", "1", "")])
    family.check("controller X", [Signal("estimate", "m", "", (2,), ("x", "y"))])


def test_the_tracking_task_judges_a_controller_that_publishes_only_the_required_members():
    """Another tracking controller: no calibration check, no baselines, no trials. The
    task scores what it publishes and nothing else, from the family's names alone."""
    n, period = 400, 0.04
    t = np.arange(n) * period
    train = np.column_stack([0.5 + 0.3 * np.cos(t / 4), 0.4 + 0.3 * np.sin(t / 4)])
    estimate = train + 0.002
    prediction = np.column_stack([0.5 + 0.3 * np.cos((t + 0.1) / 4),
                                  0.4 + 0.3 * np.sin((t + 0.1) / 4)])
    columns = {"t": t, "frame.t": t, "truth.train": train, "truth.end_effector": train + 0.01,
               "ctrl.tracking": np.ones(n), "ctrl.estimate": estimate,
               "ctrl.prediction": prediction, "ctrl.reaction_time": np.full(n, 0.1)}
    signals = [Signal("t", "s", ""), Signal("frame.t", "s", ""),
               Signal("truth.train", "m", "", (2,), ("x", "y")),
               Signal("truth.end_effector", "m", "", (2,), ("x", "y")),
               *qualified("ctrl", TARGET_TRACKING.required)]
    table = np.column_stack([columns[s.name].reshape(n, -1) for s in signals])
    task = TrainTrackingTask(settle=1.0)
    metrics = task.metrics(task_view(task, RunLog(signals, table)))
    assert metrics["estimation_rmse_m"] == pytest.approx(0.002 * np.sqrt(2), rel=1e-6)
    assert metrics["prediction_rmse_m"] < 1e-5  # the truth 0.1 s ahead (interpolated)
    assert metrics["tracking_error_m"] == pytest.approx(0.01 * np.sqrt(2), rel=1e-6)
    assert not any(key.endswith(("_cv", "_raw")) or "calibration" in key for key in metrics)
