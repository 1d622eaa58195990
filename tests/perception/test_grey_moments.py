"""Grey-level moments: sub-pixel centre and area of a blurred, anti-aliased disc."""

import math

import cv2
import numpy as np
import pytest

from handeye_hal.errors import ConfigError
from handeye_hal.types import Frame
from handeye_perception.blob import BlobPerceiver
from handeye_perception.moments import find_blob


def disc_frame(x: float, y: float, radius: float) -> Frame:
    """A white disc at (x, y) [px from the image centre] on a dark table, drawn with
    1/256-px vertices, anti-aliased and blurred like the OSCAR camera."""
    image = np.full((480, 512), 20, dtype=np.uint8)
    shift = 8
    centre = (round((256 + x) * (1 << shift)), round((240 + y) * (1 << shift)))
    cv2.circle(image, centre, round(radius * (1 << shift)), 255, -1, cv2.LINE_AA, shift)
    blurred = np.asarray(cv2.GaussianBlur(image, (5, 5), 1.0), dtype=np.uint8)
    return Frame(t=0.0, image=blurred, sequence=0)


def errors(grey: bool) -> tuple[np.ndarray, np.ndarray]:
    """Relative area error and x error [px] of a disc moved in 0.037-px steps and grown
    in 0.011-px steps."""
    area, x = [], []
    for k in range(40):
        true_x, radius = 10.0 + 0.037 * k, 30.0 + 0.011 * k
        blob = find_blob(disc_frame(true_x, -5.0, radius), grey=grey)
        area.append(blob.area / (math.pi * radius**2) - 1)
        x.append(blob.x - true_x)
    return np.array(area), np.array(x)


def test_grey_moments_resolve_sub_pixel_changes_the_mask_cannot() -> None:
    binary_area, binary_x = errors(grey=False)
    grey_area, grey_x = errors(grey=True)
    # the mask's area error jumps as edge pixels cross the threshold; the grey area's
    # error is a smooth bias, so its changes from frame to frame are far smaller
    assert np.std(np.diff(grey_area)) < 0.3 * np.std(np.diff(binary_area))
    assert np.std(np.diff(grey_area)) < 5e-4
    # the same disc as the mask sees (OpenCV's anti-aliased rim adds ≈ 0.6 px to both)
    assert abs(np.mean(grey_area) - np.mean(binary_area)) < 0.01
    assert np.max(np.abs(grey_x)) < 0.02 < np.max(np.abs(binary_x))


def test_grey_moments_of_a_disc_filling_the_image_fall_back_to_the_mask() -> None:
    blob = find_blob(disc_frame(0.0, 0.0, 400.0), grey=True)
    assert blob.visible and not blob.complete
    assert blob.area == pytest.approx(512 * 480, rel=0.01)


def test_the_perceiver_takes_grey_moments_and_refuses_others() -> None:
    assert BlobPerceiver(moments="grey").grey
    with pytest.raises(ConfigError, match="'binary' or 'grey'"):
        BlobPerceiver(moments="gray")  # type: ignore[arg-type]


def test_a_disc_whose_blurred_rim_reaches_the_border_is_not_complete() -> None:
    # the thresholded disc ends 2 px from the right border, its blurred rim beyond it
    frame = disc_frame(256 - 30 - 2.5, 0.0, 30.0)
    assert find_blob(frame).complete
    assert not find_blob(frame, grey=True).complete
    assert find_blob(disc_frame(0.0, 0.0, 30.0), grey=True).complete
