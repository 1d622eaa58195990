"""The time-to-contact controller learns to land (thesis 5.5-5.6), on a fixed seed."""

from __future__ import annotations

import numpy as np
import pytest

from handeye_hal.errors import ConfigError
from handeye_hal.recording import load_log
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

from ..conftest import SCENARIOS

SHORT = ["task.trials=40", "task.last=10", "controller.evaluations_per_round=60",
         "recording.plots=false"]


def landings(tmp_path, name, *overrides):
    scenario = load_scenario(SCENARIOS / "oscar-time-to-contact.toml", [*SHORT, *overrides])
    result = run_scenario(scenario, tmp_path / name, progress=False)
    assert result.status == "completed"
    log = load_log(tmp_path / name)
    at = (log["task.phase"] == 2) & (log["task.attempt"] == 0)
    return result.metrics, log["task.final_distance"][at]


def test_the_learning_controller_lands_where_the_untrained_one_flies_past(tmp_path):
    learned, distances = landings(tmp_path, "learned")
    untrained, _ = landings(tmp_path, "untrained", 'controller.learning="frozen"')
    assert len(distances) == 40
    # the last ten first attempts: within a few centimetres, at a fraction of the
    # untrained network's distance (which only babbles and coasts)
    assert learned["final_distance_mm"] < 40.0
    assert learned["final_distance_mm"] < 0.25 * untrained["final_distance_mm"]
    assert np.median(distances[-10:]) < np.median(distances[:10])


@pytest.mark.parametrize("override, message", [
    ('controller.inputs="ratios"', "expected one of 'differences', 'thesis'"),
    ("controller.babble=-1.0", "must be >= 0"),
    ("controller.window=2", ">= 3 ticks"),
])
def test_bad_settings_are_refused(tmp_path, override, message):
    with pytest.raises(ConfigError, match=message):  # when loaded, or when built
        scenario = load_scenario(SCENARIOS / "oscar-time-to-contact.toml", [override])
        run_scenario(scenario, tmp_path / "run", progress=False)
