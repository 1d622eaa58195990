"""The scenario seed reaches the learners' initial weights (through reset(rng))."""

import numpy as np
import pytest

from handeye_controllers.eye_in_hand import EyeInHandController
from handeye_controllers.eye_in_hand_2d import EyeInHand2DController
from handeye_controllers.local_network import LocalNetworkController
from handeye_hal.testing.conformance.controllers import perception_for, rig_for


def initial_weights(factory, seed):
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
        learners = {LocalNetworkController: lambda c: c._joints[0].learners,
                    EyeInHandController: lambda c: c._learners,
                    EyeInHand2DController: lambda c: [c._learner]}[factory](controller)
        weights = np.concatenate([learner.published for learner in learners])
        controller.reset(np.random.default_rng(seed + 100))  # a later reset keeps them
        again = np.concatenate([learner.published for learner in learners])
        np.testing.assert_array_equal(weights, again)
        controller.close()
        return weights
    finally:
        plant.close()


@pytest.mark.parametrize("factory", [LocalNetworkController, EyeInHandController,
                                     EyeInHand2DController])
def test_different_seeds_give_different_initial_weights(factory):
    np.testing.assert_array_equal(initial_weights(factory, 1), initial_weights(factory, 1))
    assert not np.array_equal(initial_weights(factory, 1), initial_weights(factory, 2))
