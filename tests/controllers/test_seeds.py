"""The scenario seed reaches the learners' initial weights (through reset(rng)), read
through the learned state every learning controller saves."""

import numpy as np
import pytest

from handeye_controllers.eye_in_hand import EyeInHandController
from handeye_controllers.eye_in_hand_2d import EyeInHand2DController
from handeye_controllers.learning.storage import load_arrays
from handeye_controllers.local_network import LocalNetworkController
from handeye_controllers.ttc.controller import TimeToContactController

from ..conftest import controller_on_fake_rig


def saved_weights(controller, directory):
    """Every learner's published weights, in the saved state's order (the bank's keys)."""
    controller.save_learned(directory)
    _, arrays = load_arrays(directory)
    keys = sorted(key for key in arrays if key.endswith(".weights"))
    assert keys, "the saved state holds no weights"
    return np.concatenate([arrays[key] for key in keys])


def initial_weights(factory, seed, tmp_path):
    with controller_on_fake_rig(factory, seed) as controller:
        weights = saved_weights(controller, tmp_path / f"{seed}-first")
        controller.reset(np.random.default_rng(seed + 100))  # a later reset keeps them
        again = saved_weights(controller, tmp_path / f"{seed}-again")
        np.testing.assert_array_equal(weights, again)
        return weights


@pytest.mark.parametrize("factory", [LocalNetworkController, EyeInHandController,
                                     EyeInHand2DController, TimeToContactController])
def test_different_seeds_give_different_initial_weights(factory, tmp_path):
    np.testing.assert_array_equal(initial_weights(factory, 1, tmp_path / "a"),
                                  initial_weights(factory, 1, tmp_path / "b"))
    assert not np.array_equal(initial_weights(factory, 1, tmp_path / "c"),
                              initial_weights(factory, 2, tmp_path / "d"))
