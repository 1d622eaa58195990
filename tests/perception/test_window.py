"""The Gaussian search window (seed 002, section 2.4) on synthetic images."""

import cv2
import numpy as np
import pytest

from handeye_hal.types import Frame
from handeye_perception.moments import find_blob
from handeye_perception.window import GaussianWindow


def disc(x, y, radius=4.0, shape=(512, 768)):
    """A white disc at (x, y) px from the image centre, drawn with sub-pixel accuracy."""
    image = np.zeros(shape, dtype=np.uint8)
    centre = (round((shape[1] / 2 + x) * 16), round((shape[0] / 2 + y) * 16))
    cv2.circle(image, centre, round(radius * 16), 255, -1, lineType=cv2.LINE_AA, shift=4)
    return Frame(t=0.0, image=image, sequence=0)


def test_the_window_finds_the_disc_without_bias_towards_the_expected_position():
    rng = np.random.default_rng(0)
    found = []
    for _ in range(200):
        window = GaussianWindow(6.0, 600, rng)  # a new table each time: the estimator's spread
        blob = window.find(disc(10.3, -4.6), np.array([13.3, -2.6]))  # expected 3, 2 px off
        found.append((blob.x, blob.y))
    exact = find_blob(disc(10.3, -4.6))
    mean = np.mean(found, axis=0)
    # unbiased [px]; without the weights the mean is pulled ≈ 0.1 px towards the expected
    assert mean == pytest.approx((exact.x, exact.y), abs=0.05)
    assert np.std(found, axis=0).max() < 1.0
    assert window.pixels < 600 < disc(0, 0).image.size / 100  # a small part of the image


def test_the_window_reports_a_target_it_cannot_see():
    window = GaussianWindow(5.0, 400, np.random.default_rng(1))
    assert not window.find(disc(100.0, 50.0), np.array([-200.0, 0.0])).visible
    edge = window.find(disc(380.0, 0.0), np.array([382.0, 0.0]))
    assert edge.visible and not edge.complete  # part of the table fell off the image


def test_bad_windows_are_refused():
    with pytest.raises(ValueError):
        GaussianWindow(0.0, 100, np.random.default_rng(0))
