"""The train scene, hand-eye calibration, the planner and the tracking run (seed 002)."""

import math

import numpy as np
import pytest

from handeye_controllers.tracking.calibration import CalibrationTable, grid_nodes
from handeye_controllers.tracking.planner import BoundedPlanner
from handeye_hal.recording import load_log
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario
from handeye_perception.moments import find_blob
from handeye_plants.scene import TrainScenePlant, world_to_pixel
from handeye_plants.scene.plant import HEIGHT, WIDTH
from handeye_plants.scene.track import Track

from ..conftest import SCENARIOS

CENTRE = np.array([WIDTH / 2, HEIGHT / 2])


def test_track_respects_speed_and_normal_acceleration():
    track = Track(speed=0.6, normal_acceleration=1.4)
    assert track.speed.max() == pytest.approx(0.6)
    assert np.max(track.speed**2 * track.curvature) <= 1.4 + 1e-9
    assert 5.0 < track.length < 10.0
    np.testing.assert_allclose(track.position(track.length), track.position(0.0), atol=1e-6)
    start, end = track.straight
    on_straight = np.array([track.position(s) for s in np.linspace(start, end, 40)])
    np.testing.assert_allclose(on_straight[:, 1], on_straight[0, 1], atol=1e-12)  # straight
    assert end - start >= 1.5  # long enough for a pass of 30 images at 0.6 m/s
    headings = np.array([track.heading(s) for s in np.linspace(0, track.length, 2000)])
    turns = np.angle(np.exp(1j * np.diff(headings)))
    assert np.max(np.abs(turns)) < 0.1  # tangent continuous, also at the joints
    for s in np.linspace(0, track.length, 50):
        x, y = track.position(s)
        assert 0 < x < 3 and 0 < y < 2


def test_calibration_table_against_a_single_linear_map():
    nodes = grid_nodes(16, 8, np.array([0.1, 0.1]), np.array([2.9, 1.9]))
    pixels = world_to_pixel(nodes) - CENTRE
    table = CalibrationTable(pixels, nodes)
    np.testing.assert_allclose(table.to_workspace(pixels[37]), nodes[37], atol=1e-9)
    rng = np.random.default_rng(0)
    points = rng.uniform([0.2, 0.2], [2.8, 1.8], (200, 2))
    seen = world_to_pixel(points) - CENTRE
    table_error = np.mean([np.linalg.norm(table.to_workspace(p) - x)
                           for p, x in zip(seen, points, strict=True)])
    linear_error = np.mean([np.linalg.norm(table.linear(p) - x)
                            for p, x in zip(seen, points, strict=True)])
    assert table_error < 0.003 and linear_error > 3 * table_error  # [m]


def test_calibration_table_round_trip():
    nodes = grid_nodes(16, 8, np.array([0.1, 0.1]), np.array([2.9, 1.9]))
    table = CalibrationTable(world_to_pixel(nodes) - CENTRE, nodes)
    rng = np.random.default_rng(2)
    for x in rng.uniform([0.15, 0.15], [2.85, 1.85], (50, 2)):
        np.testing.assert_allclose(table.to_workspace(table.to_image(x)), x, atol=2e-3)
    for x in nodes:  # exact at the nodes, both ways
        np.testing.assert_allclose(table.to_image(x), world_to_pixel(x)[0] - CENTRE,
                                   atol=1e-9)


@pytest.mark.parametrize("scale", [1.0, 1.5])
def test_planner_lags_a_steady_target_by_a_time_independent_of_its_speed(scale):
    lags = []
    for speed in (0.2, 0.4, 0.6):
        planner = BoundedPlanner(np.zeros(2), scale=scale, v_ref=0.8, a_ref=2.0, gain_ref=6.0)
        for k in range(400):
            position = planner.step(np.array([speed * 0.01 * k, 0.0]), 0.01)
        lags.append((speed * 0.01 * 399 - position[0]) / speed)  # [s]
    # 1/ω, less the one step by which the position update trails the velocity
    np.testing.assert_allclose(lags, 1 / (6.0 * scale) - 0.01, rtol=1e-3)


def test_planner_never_exceeds_its_bounds():
    planner = BoundedPlanner(np.zeros(2), scale=1.3, v_ref=0.8, a_ref=2.0)
    previous = np.zeros(2)
    dt = 0.04
    for k in range(300):
        target = np.array([1.0 + 0.5 * math.sin(0.05 * k), 0.5 * math.cos(0.03 * k)])
        planner.step(target, dt)
        assert np.linalg.norm(planner.velocity) <= 1.3 * 0.8 + 1e-9
        assert np.linalg.norm(planner.velocity - previous) <= 1.3**2 * 2.0 * dt + 1e-9
        previous = planner.velocity.copy()


def test_the_camera_sees_the_bulb_where_the_model_says():
    plant = TrainScenePlant(measurement_noise=0.0, lamp=False)
    try:
        blob = find_blob(plant.frame(), channel=0)
        expected = world_to_pixel(plant.track.position(plant.s))[0] - CENTRE
        np.testing.assert_allclose([blob.x, blob.y], expected, atol=0.2)  # px, a 4 px disc
        assert not find_blob(plant.frame(), channel=2).visible  # no lamp shown
    finally:
        plant.close()


def test_a_drop_lands_in_the_waggon_only_when_above_it():
    plant = TrainScenePlant()
    gripper = plant.devices.gripper
    with gripper:
        above = plant.track.position(plant.track.advance(plant.s, 0.1))
        plant.arm.q[:2] = above
        plant.arm.dq[:2] = 0.0
        gripper.set_active(False)
        plant.holding = True
        plant.arm.q[:2] = above + np.array([0.2, 0.0])
        gripper.set_active(False)
    assert plant.drops == [True, False]
    plant.close()


def test_tracking_run_calibrates_and_tracks(tmp_path):
    scenario = load_scenario(SCENARIOS / "train-tracking.toml", ["duration=130.0"])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    m = result.metrics
    assert m["calibration_error_mm"] < 10 < m["linear_calibration_error_mm"]
    assert m["estimation_rmse_m"] < 0.01  # the Singer filter
    assert m["prediction_rmse_m"] < m["prediction_rmse_m_cv"]
    assert m["prediction_rmse_m"] < 0.5 * m["prediction_rmse_m_raw"]
    assert m["tracking_error_m"] < 0.1
    assert (tmp_path / "run" / "plots" / "tracking.png").exists()
    # the Gaussian window: shaped from the first frames' prediction errors, then a few
    # hundred pixels a frame instead of 393 216
    assert 1.0 < m["window_sigma_px"] < 20.0
    assert m["pixels_examined_mean"] < 5000


@pytest.mark.slow
def test_loading_drops_into_the_waggon_only_when_matched(tmp_path):
    scenario = load_scenario(SCENARIOS / "waggon-loading.toml")
    m = run_scenario(scenario, tmp_path / "load", progress=False).metrics
    assert m["drops"] >= 50
    assert m["load_success_rate"] > 0.9 and m["load_success_rate_at_0.6"] > 0.85
    assert {f"load_success_rate_at_{v}" for v in (0.2, 0.4, 0.5)} <= m.keys()
    strict = load_scenario(SCENARIOS / "waggon-loading.toml",
                           ["controller.loading.match_tolerance_mm=0.1"])
    m = run_scenario(strict, tmp_path / "strict", progress=False).metrics
    assert "drops" not in m  # never matched closely enough: the magnet keeps its object


@pytest.mark.slow
def test_the_reaction_time_is_learned_in_passes_after_the_detector(tmp_path):
    scenario = load_scenario(SCENARIOS / "train-learn-rt.toml", [
        "duration=420.0", "controller.reaction_time_learning.rounds=5",
        "controller.reaction_time_learning.repeats=2"])
    result = run_scenario(scenario, tmp_path / "rt", progress=False)
    m = result.metrics
    assert 0.15 < m["reaction_time_s"] < 0.35  # from 0.1 s
    log = load_log(result.directory)
    scored = log["ctrl.rt_pass"] > 0
    new_frame = np.r_[True, np.diff(log["frame.sequence"]) != 0]
    assert np.sum(scored & new_frame) == 5 * 2 * 2 * 30  # rounds × 2 RTs × repeats × images
    train = log["truth.train"][scored]
    assert np.all(np.abs(train[:, 1] - 0.3) < 1e-9)  # every scored image on the straight
    assert train[:, 0].min() > 0.8  # and after the detector at x1 = 0.9 m


@pytest.mark.slow
def test_lambda_is_chosen_by_reaching_trials(tmp_path):
    text = (SCENARIOS / "learn-reaction-time.toml").read_text()
    start = text.index("[controller.reaction_time_learning]")
    text = text[:start] + text[text.index("[controller.lambda_search]"):]  # a fixed RT
    path = tmp_path / "lambda.toml"
    path.write_text(text)
    scenario = load_scenario(path, [
        "duration=230.0", "controller.pursuit.reaction_time_ms=230",
        "controller.lambda_search.scales=[0.75, 1.0]", "controller.lambda_search.trials=3",
        "controller.pursuit.velocity_scale=0.75",
        "controller.lambda_search.grasp_tolerance_mm=20"])
    m = run_scenario(scenario, tmp_path / "lambda", progress=False).metrics
    # at λ = 0.75 the hand's top speed (0.6 m/s) only equals the train's: it never catches up
    assert m["misses_lambda_0.75"] == 3 and m["misses_lambda_1"] < 3
    assert m["grasp_time_s_lambda_1"] < 10.0
    assert m["lambda_opt"] == 1.0  # chosen, against the initial 0.75


@pytest.mark.slow
def test_the_reaction_time_is_learned_for_each_lambda(tmp_path):
    scenario = load_scenario(SCENARIOS / "learn-reaction-time.toml", [
        "duration=540.0", "controller.lambda_search.scales=[1.0, 1.5]",
        "controller.reaction_time_learning.rounds=3",
        "controller.reaction_time_learning.repeats=2", "controller.lambda_search.trials=2",
        "controller.reaction_time_learning.shrink=1.0"])
    m = run_scenario(scenario, tmp_path / "rt-lambda", progress=False).metrics
    assert 0.1 < m["rt_s_at_lambda_1"] < 0.35 and 0.0 <= m["rt_s_at_lambda_1.5"] < 0.35
    assert m["lambda_opt"] in (1.0, 1.5)
    assert m["misses_lambda_1"] + m["misses_lambda_1.5"] < 4


def test_loading_is_scored_per_train_speed():
    from handeye_hal.runlog import RunLog
    from handeye_hal.signals import Signal
    from handeye_plants.scene.task import _loading_by_speed

    log = RunLog([Signal(f"truth.{n}", "1", n) for n in ("top_speed", "drops", "drops_in")],
                 np.column_stack([[0.2, 0.2, 0.2, 0.6, 0.6, 0.6], [0, 1, 2, 2, 3, 5.0],
                                  [0, 1, 1, 1, 2, 4.0]]))
    out = _loading_by_speed(log)
    assert out["load_success_rate_at_0.2"] == 0.5 and out["drops_at_speed_0.2"] == 2
    assert out["load_success_rate_at_0.6"] == 1.0 and out["drops_at_speed_0.6"] == 3


def test_a_hidden_train_is_found_again_by_the_whole_frame_search(tmp_path):
    text = (SCENARIOS / "train-tracking.toml").read_text().replace(
        "duration = 150.0", "duration = 140.0")
    text += ("\n[[events]]\nat = 130.0\nset = { train_visible = 0.0 }\n"
             "\n[[events]]\nat = 131.5\nset = { train_visible = 1.0 }\n")
    path = tmp_path / "hidden.toml"
    path.write_text(text)
    result = run_scenario(load_scenario(path), tmp_path / "run", progress=False)
    log = load_log(result.directory)
    t, visible = log["t"], log["features.target.visible"]
    assert np.all(visible[(t > 130.1) & (t < 131.4)] == 0)  # lost while hidden
    assert np.all(visible[(t > 131.7)] == 1)  # found at once, 0.9 m from where it vanished
    assert np.all(log.is_level("ctrl.phase", "track")[t > 125.0])  # tracking before the gap
    late = t > 133.0
    train = log["truth.train"]
    seen = np.column_stack([np.interp(log["frame.t"], t, train[:, k]) for k in (0, 1)])
    error = np.linalg.norm(log["ctrl.estimate"] - seen, axis=1)
    assert np.max(error[late]) < 0.02  # and tracked again [m]
