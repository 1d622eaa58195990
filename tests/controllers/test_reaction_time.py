"""The stochastic reaction-time search on a synthetic synchronicity."""

import numpy as np
import pytest

from handeye_controllers.tracking.reaction_time import ReactionTimeSearch


def run_search(search, optimum, rng, noise=0.002):
    """Feed distances that grow with the RT's error, as the hand lags or leads."""
    while not search.done:
        search.record(abs(search.current - optimum) * 0.6 + noise * abs(rng.standard_normal()))


def test_the_search_finds_the_optimum_from_far_away():
    rng = np.random.default_rng(3)
    search = ReactionTimeSearch(0.05, np.random.default_rng(1), rounds=40, images=10, repeats=2,
                                settle=0)
    run_search(search, 0.2, rng)
    assert search.best == pytest.approx(0.2, abs=0.03)
    costs = [cost for _, cost, _, _ in search.history]
    assert costs[-1] < costs[0]


def test_the_rt_is_fixed_after_its_rounds_and_stays_in_range():
    search = ReactionTimeSearch(0.9, np.random.default_rng(0), rounds=2, images=1, repeats=1,
                                settle=0, limits=(0.0, 1.0))
    currents = []
    for _ in range(10):
        currents.append(search.current)
        search.record(0.01)
    assert search.done and len(search.history) == 2
    assert all(0.0 <= rt <= 1.0 for rt in currents)
    assert search.current == search.best


def test_settle_images_are_not_scored():
    search = ReactionTimeSearch(0.2, np.random.default_rng(0), rounds=1, images=2, repeats=1,
                                settle=3)
    for distance in (9.0, 9.0, 9.0, 0.01, 0.01):
        search.record(distance)
    assert search.best_cost == pytest.approx(0.02)


def test_bad_options_are_refused():
    with pytest.raises(ValueError):
        ReactionTimeSearch(0.2, np.random.default_rng(0), perturbation=0.0)


def test_a_lost_target_forgets_only_the_trial_in_progress():
    search = ReactionTimeSearch(0.2, np.random.default_rng(0), rounds=1, images=2, repeats=2,
                                settle=0)
    search.record(0.01)
    search.record(0.01)  # the first trial: 0.02
    search.record(5.0)
    assert search.trial_running
    search.restart_trial()  # the second trial was cut short
    assert not search.trial_running
    search.record(0.03)
    search.record(0.03)  # the second trial again: 0.06
    assert search.best_cost == pytest.approx(0.04)


def test_the_perturbation_shrinks_each_round():
    search = ReactionTimeSearch(0.2, np.random.default_rng(0), perturbation=0.05, rounds=3,
                                images=1, repeats=1, settle=0, shrink=0.5)
    while not search.done:
        search.record(0.01)
    assert search.perturbation == pytest.approx(0.05 * 0.5**3)
    with pytest.raises(ValueError):
        ReactionTimeSearch(0.2, np.random.default_rng(0), shrink=0.0)
