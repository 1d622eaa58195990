"""The soft manipulator: mechanics, the camera's geometry, the exploration set, PyElastica."""

import itertools
import math

import numpy as np
import pytest

from handeye_hal.errors import ConfigError
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario
from handeye_plants.softmanip import SoftManipulatorPlant
from handeye_plants.softmanip.body import SoftBody, chain_poses
from handeye_plants.softmanip.model import BodyModel, rest_angles

from ..conftest import SCENARIOS


def at_rest(pressures=(0.0, 0.0, 0.0), seconds=2.0, **options):
    """The plant after ``seconds`` at constant chamber pressures (it rests by then)."""
    plant = SoftManipulatorPlant(noise=False, **options)
    valves = plant.devices.valves
    valves.activate()
    valves.set_pressures(np.asarray(pressures, dtype=float))
    for _ in range(round(seconds / 0.02)):
        plant.step(0.02)
    plant.close()
    return plant


def test_straight_at_rest_without_gravity():
    body = SoftBody()
    model = BodyModel(body)
    model.set_gravity(np.zeros(3))
    model.set_rest(rest_angles(body, np.zeros(3)), 0.0)
    model.advance(1.0)
    points, rotation = chain_poses(body, model.angles().reshape(-1, 3))
    np.testing.assert_allclose(points[-1], [0.0, 0.0, body.length], atol=1e-12)
    np.testing.assert_allclose(rotation, np.eye(3), atol=1e-12)


def test_hanging_down_it_stays_straight():
    tip = at_rest().truth()["tip_position"]
    assert np.hypot(tip[0], tip[1]) < 1e-9


@pytest.mark.parametrize("chamber", [0, 1, 2])
def test_the_body_bends_away_from_the_inflated_chamber(chamber):
    pressures = np.zeros(3)
    pressures[chamber] = 150e3
    tip = at_rest(pressures, twist=False).truth()["tip_position"]
    direction = math.degrees(math.atan2(tip[1], tip[0]))
    away = 120.0 * chamber + 180.0  # chamber k sits at 120°·k about the axis
    assert abs((direction - away + 180.0) % 360.0 - 180.0) < 1.0
    assert np.hypot(tip[0], tip[1]) > 0.02  # a clear bend: > 2 cm sideways


def chain_at_rest(pressures, gravity, payload=0.0, body=None):
    """The chain's tip (3,) [m] at rest under gravity (3,) [m/s²] in the base frame,
    without the helices' twist (the references have none)."""
    body = body or SoftBody()
    model = BodyModel(body)
    model.set_gravity(np.asarray(gravity, dtype=float))
    model.set_payload(payload)
    pressures = np.asarray(pressures, dtype=float)
    model.set_rest(rest_angles(body, pressures, twist=False), body.elongation(pressures))
    for _ in range(150):
        model.advance(0.02)
    return chain_poses(body, model.angles().reshape(-1, 3), body.elongation(pressures))[0][-1]


@pytest.mark.parametrize("pressures, gravity, payload", [
    ((0.0, 0.0, 0.0), (9.81, 0.0), 0.006),  # straight, horizontal, the balloon cap
    ((0.0, 0.0, 0.0), (9.81, 0.0), 0.021),  # ... with 15 g of water
    ((300e3, 0.0, 0.0), (0.0, 0.0), 0.0),  # the largest bend, no gravity: an arc
    ((150e3, 0.0, 0.0), (9.81, 0.0), 0.006),  # bent against gravity
    ((150e3, 0.0, 0.0), (-9.81, 0.0), 0.006),  # bent with it
    ((300e3, 0.0, 0.0), (0.0, 9.81), 0.0),  # bent, hanging down
])
def test_the_chain_rests_where_the_exact_elastica_does(pressures, gravity, payload):
    from handeye_plants.softmanip.reference import planar_tip

    exact = planar_tip(SoftBody(), np.array(pressures), gravity, payload)
    tip = chain_at_rest(pressures, (gravity[0], 0.0, gravity[1]), payload)
    gap = np.linalg.norm(tip[[0, 2]] - exact)
    assert gap < 0.5e-3, gap  # m: within 0.75 % of the length with 8 segments


def test_one_chamber_at_full_pressure_bends_it_beyond_90_degrees_without_load():
    body = SoftBody()
    kappa = body.curvature(np.array([300e3, 0.0, 0.0]))
    assert math.degrees(np.hypot(*kappa) * body.length) > 90.0  # unloaded PCC bend


def test_horizontal_sag_grows_with_payload():
    sag = [at_rest(mount_angle=math.pi / 2, payload=m).truth()["tip_position"][1]
           for m in (0.0, 0.006, 0.0125, 0.021)]
    assert sag[0] > 0.005  # it sags under its own weight (in +y, the way gravity points)
    assert all(b > a + 0.002 for a, b in itertools.pairwise(sag))


def test_a_sudden_load_rings_and_settles():
    plant = SoftManipulatorPlant(mount_angle=math.pi / 2, payload_rate=1.0, noise=False)
    for _ in range(100):
        plant.step(0.02)
    before = plant.truth()["tip_position"][1]
    plant.adjust("payload", 0.0125)
    sag = []
    for _ in range(150):
        plant.step(0.02)
        sag.append(plant.truth()["tip_position"][1])
    final = sag[-1]
    assert max(sag) > final + 0.1 * (final - before)  # overshoot: a dynamic transient
    assert abs(sag[-1] - sag[-10]) < 1e-5  # at rest again within 3 s
    plant.close()


def test_the_camera_sees_where_it_points():
    plant = at_rest((100e3, 0.0, 0.0))
    centre = plant.view_point((0.0, 0.0))
    assert np.allclose(plant.image_position(centre[None, :])[0], 0.0, atol=1e-9)
    corner = plant.view_point((150.0, -120.0))
    np.testing.assert_allclose(plant.image_position(corner[None, :])[0], [150.0, -120.0],
                               atol=1e-9)


def test_the_truth_frame_motion_is_the_motion_of_the_centre_point():
    plant = SoftManipulatorPlant(noise=False)
    camera, valves = plant.devices.camera, plant.devices.valves
    camera.activate()
    valves.activate()
    valves.set_pressures(np.array([60e3, 0.0, 0.0]))
    plant.step(0.02)
    camera.capture()
    centre = plant.view_point((0.0, 0.0))
    for _ in range(3):  # to the next frame (50 ms)
        plant.step(0.02)
    camera.capture()
    motion = plant.truth()["frame_motion"]
    np.testing.assert_allclose(motion, plant.image_position(centre[None, :])[0])
    assert np.linalg.norm(motion) > 1.0
    plant.close()


def test_bad_parameters_are_refused():
    with pytest.raises(ConfigError, match="payload"):
        SoftManipulatorPlant(payload=0.5)
    with pytest.raises(ConfigError, match="step"):
        SoftManipulatorPlant(step=0.02)


def test_the_exploration_set_is_written_and_matches_its_truth(tmp_path):
    scenario = load_scenario(SCENARIOS / "soft-manipulator-explore.toml", ["task.samples=25"])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    assert result.status == "completed"
    data = np.load(tmp_path / "run" / "data" / "explore.npz", allow_pickle=False)
    assert data["a"].shape == (25, 3) and data["dz"].shape == (25, 2)
    assert np.all(data["a"].min(axis=1) == 0.0)  # eq. 15: one chamber unactuated
    np.testing.assert_allclose(np.diff(data["a"], axis=0), data["da"][1:])
    valid = np.all(np.isfinite(data["dz"]), axis=1)
    assert valid.mean() > 0.8
    error = np.linalg.norm(data["dz"][valid] - data["dz_truth"][valid], axis=1)
    assert np.median(error) < 2.0  # px, over a whole move of chained matches
    assert result.metrics["workspace_cm2"] > 5.0
    assert (tmp_path / "run" / "plots" / "camera_views.png").exists()


@pytest.mark.slow
def test_pyelastica_agrees_on_the_tip_at_rest():
    """The same rod without the chambers' stretch: PyElastica's bending couple scales with
    the rod's dilatation (B·κ/e³), a stretched rod bending more easily under load, where
    ours keeps EI (the Kevlar keeps the section); docs/plants/soft-manipulator.md has both."""
    peer = pytest.importorskip("handeye_plants.softmanip.peer")
    body = SoftBody(axial_stiffness=1e9)  # no stretch
    horizontal, down = (0.0, 9.81, 0.0), (0.0, 0.0, 9.81)
    cases = [((0.0, 0.0, 0.0), 0.0, horizontal), ((0.0, 0.0, 0.0), 0.006, horizontal),
             ((0.0, 0.0, 0.0), 0.021, horizontal), ((300e3, 0.0, 0.0), 0.0, down),
             ((150e3, 150e3, 0.0), 0.006, horizontal), ((150e3, 0.0, 0.0), 0.006, (9.81, 0, 0))]
    for pressures, payload, gravity in cases:
        ours = chain_at_rest(pressures, gravity, payload, body)
        theirs = peer.rod_at_rest(body, np.array(pressures), payload=payload,
                                  gravity=np.array(gravity)).tip
        gap = np.linalg.norm(ours - theirs)
        assert gap < 0.025 * body.length, (pressures, payload, gap)  # 1.7 mm
