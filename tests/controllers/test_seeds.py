"""The scenario seed reaches the learners' initial weights (through reset(rng)), read
through the learned state every learning controller saves."""

import numpy as np
import pytest

from handeye_controllers.eye_in_hand import EyeInHandController
from handeye_controllers.eye_in_hand_2d import EyeInHand2DController
from handeye_controllers.learning.storage import load_arrays
from handeye_controllers.local_network import LocalNetworkController
from handeye_controllers.ttc.controller import TimeToContactController
from handeye_hal.testing.conformance.controllers import perception_for, rig_for


def saved_weights(controller, directory):
    """Every learner's published weights, in the saved state's order (the bank's keys)."""
    controller.save_learned(directory)
    _, arrays = load_arrays(directory)
    keys = sorted(key for key in arrays if key.endswith(".weights"))
    assert keys, "the saved state holds no weights"
    return np.concatenate([arrays[key] for key in keys])


def initial_weights(factory, seed, tmp_path):
    spec = factory.conformance if hasattr(factory, "conformance") else {}
    plant = rig_for(factory.requires, int(spec.get("joints", 3)))
    try:
        for device in plant.devices.present().values():
            device.activate()
        perception = perception_for(spec.get("perception", {}))
        camera = plant.devices.camera
        perception.reset(camera.intrinsics if camera else None, np.random.default_rng(0))
        controller = factory(plant.devices.describe(0.02, perception.signals()))
        controller.reset(np.random.default_rng(seed))
        weights = saved_weights(controller, tmp_path / f"{seed}-first")
        controller.reset(np.random.default_rng(seed + 100))  # a later reset keeps them
        again = saved_weights(controller, tmp_path / f"{seed}-again")
        np.testing.assert_array_equal(weights, again)
        controller.close()
        return weights
    finally:
        plant.close()


@pytest.mark.parametrize("factory", [LocalNetworkController, EyeInHandController,
                                     EyeInHand2DController, TimeToContactController])
def test_different_seeds_give_different_initial_weights(factory, tmp_path):
    np.testing.assert_array_equal(initial_weights(factory, 1, tmp_path / "a"),
                                  initial_weights(factory, 1, tmp_path / "b"))
    assert not np.array_equal(initial_weights(factory, 1, tmp_path / "c"),
                              initial_weights(factory, 2, tmp_path / "d"))
