"""The waggon-loading release rule (seed 002, section 4)."""

import numpy as np
import pytest

from handeye_controllers.tracking.release import ReleaseRule


def rule():
    return ReleaseRule(tolerance=0.01, frames=4, max_acceleration=0.3, reload_time=1.0,
                       fall_time=0.1)


def still_waggon(position):
    return lambda dt: np.asarray(position, dtype=float)


def test_four_matched_calm_images_release_once_then_reload():
    r = rule()
    hand, v = np.array([1.0, 0.3]), np.zeros(2)
    for k in range(3):
        r.count(0.005, 0.1, True)
        assert r.magnet(0.1 * k, hand, v, still_waggon(hand))  # not yet: holds
    r.count(0.005, 0.1, True)
    assert not r.magnet(0.4, hand, v, still_waggon(hand)) and r.releases == 1
    assert not r.magnet(0.9, hand, v, still_waggon(hand))  # still reloading
    assert r.magnet(1.5, hand, v, still_waggon(hand)) and r.matched == 0  # the next object


@pytest.mark.parametrize("error, acceleration, visible", [
    (0.02, 0.1, True),  # too far
    (0.005, 0.5, True),  # the waggon is turning
    (0.005, 0.1, False),  # not seen
])
def test_one_bad_image_restarts_the_count(error, acceleration, visible):
    r = rule()
    for _ in range(3):
        r.count(0.005, 0.1, True)
    r.count(error, acceleration, visible)
    assert r.matched == 0


def test_no_release_when_the_object_would_land_beside_the_waggon():
    r = rule()
    for _ in range(4):
        r.count(0.005, 0.1, True)
    hand = np.array([1.0, 0.3])
    # matched now, but the hand moves sideways at 0.2 m/s: 2 cm off after the 0.1 s fall
    assert r.magnet(0.4, hand, np.array([0.0, 0.2]), still_waggon(hand))
    assert r.releases == 0 and r.landing_error == pytest.approx(0.02)


def test_bad_rules_are_refused():
    with pytest.raises(ValueError):
        ReleaseRule(tolerance=0.0, frames=4, max_acceleration=0.3, reload_time=1.0,
                    fall_time=0.1)
