"""The local-GPR visual servo and its Broyden baseline on the soft manipulator."""

import numpy as np
import pytest

from handeye_controllers.gpr.pretraining import load_pretraining
from handeye_hal.errors import ConfigError
from handeye_hal.recording import load_log
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

from ..conftest import SCENARIOS


@pytest.fixture
def exploration(soft_exploration):
    return soft_exploration


def servo(name, exploration, tmp_path, *overrides):
    scenario = load_scenario(SCENARIOS / f"{name}.toml",
                             [f'controller.pretrain="{exploration}"', "recording.plots=false",
                              *overrides])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    assert result.status == "completed"
    return result, load_log(tmp_path / "run")


def test_every_command_keeps_a_chamber_unactuated(exploration, tmp_path):
    result, log = servo("soft-point-to-point", exploration, tmp_path, "duration=20.0")
    commands = log["p_cmd"][np.all(np.isfinite(log["p_cmd"]), axis=1)]
    assert len(commands) > 100
    assert np.all(commands.min(axis=1) == 0.0)  # eq. 15, on every command
    assert np.all(commands <= 300e3)
    assert result.metrics["targets_reached"] >= 1


@pytest.mark.slow
def test_learning_on_line_beats_the_pretrained_model_on_a_changed_robot(exploration, tmp_path):
    """Pre-trained hanging down on 30 samples, run horizontal with 15 g at the tip: the
    second ∞ cycle is followed better with on-line learning than without."""
    changed = ["task.cycles=2", "duration=90.0", "controller.samples=30",
               "controller.clusters=3", "plant.mount_angle_deg=90", "plant.payload_g=15"]
    learned, _ = servo("soft-infinity-scarce", exploration, tmp_path / "on", *changed)
    frozen, _ = servo("soft-infinity-scarce", exploration, tmp_path / "off", *changed,
                      "controller.learn=false")
    assert learned.metrics["rmse_cycle2_px"] < frozen.metrics["rmse_cycle2_px"] - 0.5


def test_the_broyden_baseline_runs_the_same_task(exploration, tmp_path):
    result, _ = servo("soft-point-to-point", exploration, tmp_path, "duration=20.0",
                      f'controller={{ name = "broyden", pretrain = "{exploration}" }}')
    assert result.metrics["targets_reached"] >= 1


def test_the_pretraining_set_is_filtered_and_checked(exploration, tmp_path):
    x, y = load_pretraining(exploration)
    assert x.shape[1] == 5 and y.shape[1] == 3 and len(x) > 300
    np.testing.assert_array_equal(x[:, :3].min(axis=1), 0.0)  # the moves' starts: eq. 15
    with pytest.raises(ConfigError, match="no pre-training set"):
        load_pretraining(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, a=np.zeros((3, 3)))
    with pytest.raises(ConfigError, match="not an exploration set"):
        load_pretraining(bad)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match="not an exploration set"):
        load_pretraining(garbage)
