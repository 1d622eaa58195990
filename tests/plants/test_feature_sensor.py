"""The feature sensor (simmel's camera, the thesis's condition for chapter 5): OSCAR's
``sensor = "features"`` reports what rendering and measuring the frame gives, to within
the rendering's error, without rendering; the perceiver ``scene`` reads it and refuses
frames without it; 5.6.1's noise has the declared standard deviations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from handeye_controllers.ttc.controller import thesis_noise, thesis_sigma
from handeye_hal.errors import ConfigError
from handeye_hal.remote.describe import frame_from_wire, frame_to_wire
from handeye_hal.types import CameraIntrinsics, Frame
from handeye_perception.blob import BlobPerceiver
from handeye_perception.scene import ScenePerceiver
from handeye_plants.oscar import OscarPlant
from handeye_plants.oscar import camera as lens


@pytest.fixture
def plants():
    made = []

    def make(**options):
        made.append(OscarPlant(**options))
        return made[-1]

    yield make
    for plant in made:
        plant.close()


def _intrinsics() -> CameraIntrinsics:
    return CameraIntrinsics(width=lens.WIDTH, height=lens.HEIGHT, K=np.eye(3),
                            frame_period=0.04)


@pytest.mark.parametrize("q, place, effects", [
    ([0.0, -0.81, 2.84], (0.8, 0.0), {}),                       # every lens effect on
    ([0.2, -0.7, 2.6], (0.85, 0.12), {}),
    ([0.0, -0.81, 2.84], (0.78, 0.03), {"tilt": False, "offset": False,
                                         "distortion": False}),  # a pinhole
])
def test_the_sensed_features_are_the_rendered_and_measured_ones(plants, q, place, effects):
    """On a still scene, within the rendering's error (exact pixel coverage, grey
    moments): 0.05 px in the centre; the measured area is 0.2-1.0 % larger than the
    projected disc's (measured: the grey moments' rim), never smaller."""
    options = {"noise": False, "exact_coverage": True, "object_radius": 0.03, **effects}
    rendered, sensed = plants(**options), plants(**options, sensor="features")
    blob = BlobPerceiver(moments="grey")
    blob.reset(_intrinsics(), np.random.default_rng(0))
    for plant in (rendered, sensed):
        plant.place_robot(np.array(q))
        plant.place_object(*place)
    measured = blob.perceive(rendered.frame())
    frame = sensed.frame()
    assert not np.any(frame.image != lens.TABLE)  # nothing was rendered
    assert frame.features["visible"] == 1 and frame.features["complete"] == 1
    np.testing.assert_allclose(frame.features["centre"], measured["centre"], atol=0.05)
    assert 0 < float(measured["area"]) / frame.features["area"] - 1 < 0.012
    scene = ScenePerceiver()
    scene.reset(_intrinsics(), np.random.default_rng(0))
    read = scene.perceive(frame)
    np.testing.assert_array_equal(read["centre"], frame.features["centre"])


def test_the_frame_edge_cuts_the_disc_and_an_unbounded_sensor_does_not(plants):
    q, place = np.array([0.0, -0.81, 2.84]), (0.8, 0.16)  # the disc at the image's edge
    edged = plants(noise=False, sensor="features", object_radius=0.03)
    unbounded = plants(noise=False, sensor="features", object_radius=0.03, frame_edge=False,
                       distortion=False)
    whole = plants(noise=False, sensor="features", object_radius=0.03, distortion=False)
    for plant in (edged, unbounded, whole):
        plant.place_robot(q)
        plant.place_object(*place)
    cut, seen = edged.frame().features, unbounded.frame().features
    assert cut["visible"] == 1 and cut["complete"] == 0
    assert seen["complete"] == 1 and seen["area"] > 1.2 * cut["area"]
    assert whole.frame().features["complete"] == 0  # the same pinhole, with its edge
    # an unbounded sensor measures the disc 1 mm from the lens
    unbounded.place_object(0.8, 0.0)
    unbounded.place_hand(np.array([0.8, 0.0, 0.001]))
    near = unbounded.frame().features
    assert near["visible"] == 1 and near["area"] > 1e6


def test_a_sensor_without_an_edge_needs_no_distortion_and_a_known_kind(plants):
    with pytest.raises(ConfigError, match="frame_edge: a camera without a frame edge"):
        plants(sensor="features", frame_edge=False)
    with pytest.raises(ConfigError, match="sensor: expected 'pixels' or 'features'"):
        plants(sensor="lidar")


def test_the_scene_perceiver_refuses_a_frame_without_features():
    scene = ScenePerceiver()
    scene.reset(_intrinsics(), np.random.default_rng(0))
    frame = Frame(t=0.0, image=np.zeros((lens.HEIGHT, lens.WIDTH), np.uint8), sequence=3)
    with pytest.raises(ConfigError, match="frame 3 has no visible, centre, area, complete"):
        scene.perceive(frame)


def test_sensed_features_cross_the_wire_with_their_frame(plants):
    plant = plants(noise=False, sensor="features")
    frame = plant.frame()
    again = frame_from_wire(frame_to_wire(frame), None)
    assert set(again.features) == set(frame.features)
    for key, value in frame.features.items():
        np.testing.assert_array_equal(again.features[key], value)


def test_the_thesis_noise_has_the_declared_standard_deviations():
    area = 2500.0
    sigma = thesis_sigma(area, 3.0)
    np.testing.assert_allclose(sigma, 3.0 * np.array([0.010 / 50, 0.016 / 50,
                                                      0.0036 * 50 / (2 * area * 50)]))
    assert thesis_sigma(area, 0.0) is None
    rng = np.random.default_rng(7)
    draws = [thesis_noise(np.zeros(3), np.zeros(3), sigma, rng) for _ in range(20000)]
    xi0 = np.array([d[0] for d in draws])
    xi1 = np.array([d[1] for d in draws])
    np.testing.assert_allclose(xi0.std(axis=0), 2 * sigma, rtol=0.03)
    np.testing.assert_allclose(xi1.std(axis=0), 7 * sigma, rtol=0.03)
    assert abs(np.corrcoef(xi0[:, 0], xi1[:, 0])[0, 1]) < 0.03  # drawn apart
    assert math.isclose(float(np.mean(xi0[:, 2])), 0.0, abs_tol=4 * 2 * sigma[2] / 141)
