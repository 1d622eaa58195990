"""The local-network controller: it learns online, saves and reloads, refuses bad rigs."""

import math

import numpy as np
import pytest

from handeye_controllers.local_network import LocalNetworkController
from handeye_hal.errors import ConfigError
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario
from handeye_hal.testing import FakeArmPlant
from handeye_hal.types import JointState, Observation, PressureState, Reference

from ..conftest import SCENARIOS


@pytest.mark.slow
def test_learns_the_sine_online_and_beats_the_pid(tmp_path):
    duration = f"duration={6 * 2 * math.pi}"
    network = run_scenario(load_scenario(SCENARIOS / "softarm-sine-network.toml", [duration]),
                           tmp_path / "net", progress=False).metrics
    pid = run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid.toml", [duration]),
                       tmp_path / "pid", progress=False).metrics
    assert network["max_error_deg"] < 3.0
    assert network["rms_error_deg"] * 3 < pid["rms_error_deg"]
    assert network["hysteresis_area_deg2"] * 5 < pid["hysteresis_area_deg2"]


def observations(n=40, dt=0.02):
    for i in range(n):
        t = i * dt
        q = np.array([0.2 * math.sin(t)])
        yield (Observation(t=t, joints=JointState(t, q, np.full(1, np.nan)),
                           pressures=PressureState(t, np.array([2.2e5, 2.2e5]))),
               Reference(t=t, q=np.array([0.3 * math.sin(t)]),
                         dq=np.array([0.3 * math.cos(t)]), ddq=np.array([-0.3 * math.sin(t)])))


def test_saved_state_reloads_to_identical_outputs(tmp_path):
    plant = FakeArmPlant(joints=1, valves=True, supply=6e5)
    rig = plant.devices.describe(0.02)
    first = LocalNetworkController(rig, exploration=0.0, granularity=(4, 6))
    first.reset(np.random.default_rng(1))
    for obs, ref in observations():
        first.step(obs, ref)
    first.save_learned(tmp_path / "learned")
    assert (tmp_path / "learned" / "state.json").exists()
    second = LocalNetworkController(rig, exploration=0.0, granularity=(4, 6))
    second.reset(np.random.default_rng(99))  # other initial weights...
    second.load_learned(tmp_path / "learned")  # ...replaced by the learned ones
    for controller in (first, second):
        controller.reset(np.random.default_rng(3))
    outputs = [[c.step(obs, ref).pressures for obs, ref in observations(10)]
               for c in (first, second)]
    np.testing.assert_array_equal(np.array(outputs[0]), np.array(outputs[1]))
    other = LocalNetworkController(rig, hidden=7)
    with pytest.raises(ConfigError, match="hidden"):
        other.load_learned(tmp_path / "learned")
    plant.close()


def test_background_learning_runs_beside_the_loop():
    plant = FakeArmPlant(joints=1, valves=True, supply=6e5)
    controller = LocalNetworkController(plant.devices.describe(0.02), learning="thread")
    controller.reset(np.random.default_rng(0))
    try:
        for obs, ref in observations(60):
            command = controller.step(obs, ref)
            assert command.pressures.shape == (2,)
            assert np.all((command.pressures >= 0) & (command.pressures <= 4.4e5))
    finally:
        controller.close()
    plant.close()


def test_refuses_a_rig_without_pressure_pairs():
    plant = FakeArmPlant(joints=2)
    with pytest.raises(ConfigError, match="valves"):
        LocalNetworkController(plant.devices.describe(0.02))
    plant.close()
