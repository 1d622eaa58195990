"""The learner bank: every learner fed, the best one driving, trained only when asked,
saved and restored under one key scheme; states saved before it still load."""

from __future__ import annotations

import numpy as np
import pytest

from handeye_controllers.eye_in_hand_2d import EyeInHand2DController
from handeye_controllers.learning.bank import LearnerBank
from handeye_controllers.learning.memory import HypercubeBins
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.storage import load_arrays, save_arrays
from handeye_controllers.local_network import LocalNetworkController
from handeye_controllers.ttc.controller import TimeToContactController
from handeye_hal.errors import ConfigError

from ..conftest import controller_on_fake_rig

NETWORK = Network(2, 3, 1)


def samples(n, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (n, 2))
    return x, np.tanh(x[:, :1] - 0.5 * x[:, 1:])


def bank_of(granularities=(2, 4), learning="inline", seed=0):
    memories = [HypercubeBins([-1, -1], [1, 1], cells, n_outputs=1) for cells in granularities]
    weights = NETWORK.initial_weights(np.random.default_rng(seed), scale=0.3)
    return LearnerBank(NETWORK, memories, weights, learning=learning,
                       evaluations_per_round=40, min_samples=2)


def test_every_learner_gets_every_sample_and_only_the_driver_trains():
    bank = bank_of()
    for x, y in zip(*samples(200), strict=True):
        bank.add(x, y)
    assert [len(learner.memory) for learner in bank.learners] == [4, 16]  # one per bin
    assert len(bank.recent) == 50  # the newest
    before = [learner.published.copy() for learner in bank.learners]
    bank.select()
    bank.train()
    trained = [not np.array_equal(b, learner.published)
               for b, learner in zip(before, bank.learners, strict=True)]
    assert trained.count(True) == 1 and trained[bank.driver]
    assert [learner.rounds for learner in bank.learners].count(1) == 1


def test_the_driver_is_the_learner_that_fits_the_newest_samples_best():
    bank = bank_of(granularities=(2, 4, 8))
    x, y = samples(60)
    for xi, yi in zip(x, y, strict=True):
        bank.add(xi, yi)
    fine = bank.learners[2]
    for _ in range(30):  # train the finest learner alone, far past the others
        fine.train_round()
    assert bank.select() is fine and bank.driver == 2
    np.testing.assert_array_equal(bank.weights(), fine.published)
    bank.forget()
    assert len(bank.recent) == 0 and all(len(learner.memory) == 0 for learner in bank.learners)


def test_a_saved_state_comes_back_whole_and_one_learner_seeds_every_learner(tmp_path):
    bank = bank_of()
    for x, y in zip(*samples(30), strict=True):
        bank.add(x, y, quality=float(x[0] > 0))
    bank.learners[1].train_round()
    arrays = bank.arrays(prefix="j0.")
    assert sorted(arrays) == [f"j0.l{k}.{part}" for k in (0, 1)
                              for part in ("quality", "weights", "x", "y")]
    other = bank_of(seed=5)
    other.restore(other.read_state(arrays, "test state", prefix="j0."))
    for mine, theirs in zip(bank.learners, other.learners, strict=True):
        np.testing.assert_array_equal(mine.published, theirs.published)
        for a, b in zip(mine.memory.contents(), theirs.memory.contents(), strict=True):
            np.testing.assert_array_equal(np.sort(a, axis=0), np.sort(b, axis=0))
    single = {k.replace("j0.", ""): v for k, v in arrays.items() if ".l0." in k}
    three = bank_of(granularities=(1, 2, 4))
    three.restore(three.read_state(single, "test state"))
    assert [len(learner.memory) for learner in three.learners] == [1, 4, 4]
    for learner in three.learners:
        np.testing.assert_array_equal(learner.published, bank.learners[0].published)


def test_a_state_that_does_not_fit_is_refused_before_anything_changes():
    bank = bank_of()
    for x, y in zip(*samples(10), strict=True):
        bank.add(x, y)
    arrays = bank.arrays()
    three = bank_of(granularities=(1, 2, 4))
    with pytest.raises(ConfigError, match="has 2 learners; this controller has 3"):
        three.read_state(arrays, "learned state in 'x'")
    target = bank_of(seed=9)
    weights = [learner.published.copy() for learner in target.learners]
    broken = dict(arrays, **{"l1.y": arrays["l1.y"][:-1]})
    with pytest.raises(ConfigError, match=r"'l1\.y' has shape"):
        target.restore(target.read_state(broken, "learned state in 'x'"))
    for before, learner in zip(weights, target.learners, strict=True):  # untouched
        np.testing.assert_array_equal(before, learner.published)
        assert len(learner.memory) == 0


def test_a_time_to_contact_state_saved_before_the_bank_loads(tmp_path):
    with controller_on_fake_rig(TimeToContactController) as controller:
        n_inputs, n_weights = controller.network.n_inputs, controller.network.n_weights
        weights = np.linspace(-1, 1, n_weights)
        x = np.random.default_rng(2).normal(size=(7, n_inputs))
        save_arrays(tmp_path / "old", {"controller": "time-to-contact",
                                       "hidden": controller.network.n_hidden},
                    {"weights": weights, "x": x, "y": np.ones((7, 3))})
        controller.load_learned(tmp_path / "old")
        controller.save_learned(tmp_path / "new")
        description, arrays = load_arrays(tmp_path / "new")
        assert description["layout"] == "learner-bank/1"
        np.testing.assert_array_equal(arrays["l0.weights"], weights)
        np.testing.assert_array_equal(arrays["l0.x"], x)


def test_a_local_network_state_saved_before_the_bank_loads(tmp_path):
    with controller_on_fake_rig(LocalNetworkController, joints=2) as controller:
        controller.save_learned(tmp_path / "new")
        description, arrays = load_arrays(tmp_path / "new")
        old = {k: v for k, v in arrays.items() if not k.endswith(".quality")}
        old["j0.l0.weights"] = np.full_like(old["j0.l0.weights"], 0.25)
        del description["layout"], description["format"]
        save_arrays(tmp_path / "old", description, old)  # the layout of before: no qualities
        controller.load_learned(tmp_path / "old")
        controller.save_learned(tmp_path / "again")
        _, again = load_arrays(tmp_path / "again")
        np.testing.assert_array_equal(again["j0.l0.weights"], 0.25)


def test_the_icann_controller_saves_and_loads_its_learned_state(tmp_path):
    with controller_on_fake_rig(EyeInHand2DController) as controller, \
            controller_on_fake_rig(EyeInHand2DController) as other, \
            controller_on_fake_rig(TimeToContactController) as ttc:
        bank = controller.bank
        for k in range(5):
            bank.add(np.array([0.1 * k, -0.1, 0.2]), np.array([0.01 * k, 0.0]))
        bank.train()
        controller.save_learned(tmp_path / "icann")
        other.load_learned(tmp_path / "icann")
        np.testing.assert_array_equal(other.bank.weights(), bank.weights())
        assert len(other.bank.driving.memory) == 5
        ttc.save_learned(tmp_path / "ttc")
        with pytest.raises(ConfigError, match="'time-to-contact'"):
            other.load_learned(tmp_path / "ttc")
