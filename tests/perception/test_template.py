"""The template perceiver: known shifts recovered, sub-pixel, rotation, tracked targets."""

import math

import cv2
import numpy as np
import pytest

from handeye_hal.errors import ConfigError
from handeye_hal.types import CameraIntrinsics, Frame
from handeye_perception.matching import match
from handeye_perception.template import TemplatePerceiver

SIZE = 400
CAMERA = CameraIntrinsics(width=SIZE, height=SIZE, K=np.array([[283.0, 0, 200], [0, 283, 200],
                                                               [0, 0, 1]]),
                          distortion=np.zeros(2), frame_period=0.05, channels=3)


def texture(seed=0, size=800):
    """A random, smooth, colourful texture (blobs of every size)."""
    rng = np.random.default_rng(seed)
    image = np.zeros((size, size, 3), np.float32)
    for scale in (4, 16, 64):
        noise = rng.uniform(0, 255, (size // scale, size // scale, 3)).astype(np.float32)
        image += cv2.resize(noise, (size, size), interpolation=cv2.INTER_CUBIC) / 3
    return np.clip(image, 0, 255).astype(np.uint8)


def view(scene, dx=0.0, dy=0.0, angle=0.0):
    """The 400 × 400 window of ``scene`` whose content is shifted by (dx, dy) px and turned
    by ``angle`` degrees about the window's centre."""
    centre = (scene.shape[1] / 2, scene.shape[0] / 2)
    matrix = cv2.getRotationMatrix2D(centre, angle, 1.0)
    matrix[:, 2] += [dx - (scene.shape[1] - SIZE) / 2, dy - (scene.shape[0] - SIZE) / 2]
    return cv2.warpAffine(scene, matrix, (SIZE, SIZE), flags=cv2.INTER_LINEAR)


def perceive(perceiver, images):
    perceiver.reset(CAMERA, np.random.default_rng(0))
    return [perceiver.perceive(Frame(t=0.05 * k, image=image, sequence=k))
            for k, image in enumerate(images)]


@pytest.mark.parametrize("shift", [(7, -3), (-25, 12), (40, 33), (0, 0)])
def test_integer_shifts_are_recovered_exactly(shift):
    scene = texture()
    first, second = perceive(TemplatePerceiver(subpixel=False),
                             [view(scene), view(scene, *shift)])
    assert np.all(np.isnan(first["motion"]))  # nothing to compare the first frame with
    assert second["motion"].tolist() == list(map(float, shift))
    assert second["motion_score"] > 0.999


def test_the_sub_pixel_peak_recovers_fractional_shifts():
    scene = texture(1)
    errors = {True: [], False: []}
    for dx, dy in [(3.25, -1.5), (10.7, 4.4), (-6.4, 8.8), (0.5, -0.25)]:
        for subpixel in (True, False):
            motion = perceive(TemplatePerceiver(subpixel=subpixel),
                              [view(scene), view(scene, dx, dy)])[1]["motion"]
            errors[subpixel].append(float(np.hypot(motion[0] - dx, motion[1] - dy)))
    assert max(errors[True]) < 0.15  # px
    assert np.mean(errors[True]) < 0.5 * np.mean(errors[False])


def test_a_turn_below_5_degrees_costs_less_than_3_px():
    """Seed 003, section II-B: < 5° between frames gives < 3 px of motion error."""
    scene = texture(2)
    for angle in (1.0, 3.0, 5.0):
        motion = perceive(TemplatePerceiver(), [view(scene), view(scene, 12, -8, angle)])[1]
        assert np.hypot(motion["motion"][0] - 12, motion["motion"][1] + 8) < 3.0, angle


def test_a_featureless_view_gives_no_motion():
    grey = np.full((SIZE, SIZE, 3), 90, np.uint8)
    motion = perceive(TemplatePerceiver(), [grey, grey])[1]
    assert np.all(np.isnan(motion["motion"]))


def test_targets_are_tracked_then_dead_reckoned_out_of_view():
    scene = texture(3, size=1200)
    perceiver = TemplatePerceiver(targets=[[60.0, -40.0], [-100.0, 90.0]], target_search=40)
    path = [(0, 0), (20, 10), (45, 20), (80, 30), (120, 30), (150, 30)]
    features = perceive(perceiver, [view(scene, dx, dy) for dx, dy in path])
    for (dx, dy), f in zip(path, features, strict=True):
        for k, (x, y) in enumerate([(60.0, -40.0), (-100.0, 90.0)]):
            where = np.array([x + dx, y + dy])
            inside = np.all(np.abs(where) <= SIZE / 2 - 50)
            assert f["target_visible"][k] == float(inside)
            # found: where it is; lost: still where the frames' motion puts it
            np.testing.assert_allclose(f["targets"][k], where, atol=0.6)


def test_targets_whose_template_leaves_the_frame_are_refused():
    with pytest.raises(ConfigError, match="inside the 400 × 400 px frame"):
        TemplatePerceiver(targets=[[180.0, 0.0]]).reset(CAMERA, np.random.default_rng(0))


def test_match_refuses_a_region_too_small():
    image = texture()[:SIZE, :SIZE]
    assert match(image, image[:50, :50], (0, 0, 30, 30)) is None
    found = match(image, image[100:150, 200:250], (150, 50, 300, 200))
    assert found is not None and np.hypot(found.x - 200.0, found.y - 100.0) < 0.02
    assert math.isclose(found.score, 1.0, abs_tol=1e-5)
