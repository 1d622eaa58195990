"""Choosing λ by J = α·mean T_grasp + λ."""

import pytest

from handeye_controllers.tracking.velocity import VelocityScaleSearch


def test_each_candidate_gets_its_trials_then_the_cheapest_is_kept():
    search = VelocityScaleSearch([0.5, 1.0, 2.0], trials=2, alpha=1.0, timeout=10.0)
    tried = []
    times = {0.5: 6.0, 1.0: 3.0, 2.0: 2.5}  # J = 6.5, 4.0, 4.5
    while not search.done:
        tried.append(search.current)
        search.record(times[search.current])
    assert tried == [0.5, 0.5, 1.0, 1.0, 2.0, 2.0]
    assert search.best == 1.0 and search.current == 1.0


def test_a_miss_counts_as_the_timeout_and_alpha_weighs_time():
    search = VelocityScaleSearch([1.0, 2.0], trials=2, alpha=10.0, timeout=5.0)
    for t in (2.0, None, 3.0, 3.0):  # λ = 1: mean 3.5 (one miss), λ = 2: mean 3.0
        search.record(t)
    assert search.results[0].misses == 1
    assert search.results[0].cost(10.0) == pytest.approx(36.0)
    assert search.best == 2.0  # time weighs more than smoothness with α = 10 /s


@pytest.mark.parametrize("options", [dict(candidates=[]), dict(candidates=[0.0]),
                                     dict(candidates=[1.0], trials=0),
                                     dict(candidates=[1.0], alpha=-1.0)])
def test_bad_options_are_refused(options):
    candidates = options.pop("candidates")
    with pytest.raises(ValueError):
        VelocityScaleSearch(candidates, **options)
