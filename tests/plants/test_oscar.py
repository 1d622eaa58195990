"""OSCAR-6: kinematics, camera model, vision pipeline, trajectory generator, the task."""

import json
import math

import cv2
import numpy as np
import pytest

from handeye_hal.errors import ConfigError
from handeye_hal.recording import load_log
from handeye_hal.runner import build, run_scenario
from handeye_hal.scenario import load_scenario
from handeye_hal.types import Frame
from handeye_perception.moments import find_blob
from handeye_plants.oscar import OscarPlant, forward_kinematics, inverse_kinematics, tool_pose
from handeye_plants.oscar import camera as lens
from handeye_plants.oscar.trajectory import INTERRUPT, TrajectoryGenerator

from ..conftest import SCENARIOS, blob_perception, camera_rig, with_features

B = [0.46, 0.0, 0.0, 0.50, 0.0, 0.21]
E = [0.0, 0.51, 0.0, 0.0, 0.0, 0.0]
ALPHA = np.radians([-90, 0, 90, -90, 90, 0])


def elementary(theta, b, e, alpha):
    """Rz(θ)·Tz(b)·Tx(e)·Rx(α) built from its four factors (independent of the plant's)."""
    def rz(a):
        m = np.eye(4)
        m[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
        return m

    def rx(a):
        m = np.eye(4)
        m[1:3, 1:3] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
        return m

    tz, tx = np.eye(4), np.eye(4)
    tz[2, 3], tx[0, 3] = b, e
    return rz(theta) @ tz @ tx @ rx(alpha)


def test_forward_kinematics_at_known_poses_and_against_dh_products():
    np.testing.assert_allclose(forward_kinematics(np.zeros(6))[:3, 3], [0.51, 0, 1.17],
                               atol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 6)
        expected = np.eye(4)
        for i in range(6):
            expected = expected @ elementary(q[i], B[i], E[i], ALPHA[i])
        np.testing.assert_allclose(forward_kinematics(q), expected, atol=1e-12)
    # joint 1 turns the arm about the vertical axis
    turned = forward_kinematics(np.array([math.pi / 2, 0, 0, 0, 0, 0]))[:3, 3]
    np.testing.assert_allclose(turned, [0, 0.51, 1.17], atol=1e-12)


def test_joint_5_keeps_the_camera_looking_down_and_ik_round_trips():
    rng = np.random.default_rng(1)
    for _ in range(20):
        target = np.array([rng.uniform(0.6, 0.95), rng.uniform(-0.3, 0.3),
                           rng.uniform(0.25, 0.55)])
        q = inverse_kinematics(target)
        pose = tool_pose(q)
        np.testing.assert_allclose(pose[:3, 3], target, atol=1e-6)
        np.testing.assert_allclose(pose[:3, 2], [0, 0, -1], atol=1e-9)
        assert q[1] < 0 and q[2] > math.pi / 2  # elbow up
    with pytest.raises(ValueError, match="out of reach"):
        inverse_kinematics([3.0, 0.0, 0.3])


def test_projection_of_known_points_and_distortion():
    plain = lens.LensEffects(tilt=False, offset=False, distortion=False, blur=False,
                             noise=False)
    pixels = lens.project(np.array([[0.0, 0.0, 1.0], [0.1, -0.05, 0.5]]), plain)
    np.testing.assert_allclose(pixels, [[256, 240], [256 + 140, 240 - 70]], atol=1e-9)
    shifted = lens.project(np.array([[0.0, 0.0, 1.0]]),
                           lens.LensEffects(tilt=False, distortion=False, blur=False,
                                            noise=False))
    np.testing.assert_allclose(shifted, [[256 + 46, 240 + 30]])
    # distortion: r_d = r (1 + k1 r² + k2 r⁴); inverting it recovers the ideal radius
    point = np.array([[0.12, 0.09, 0.5]])
    ideal = lens.project(point, plain)[0] - [256, 240]
    distorted = lens.project(point, lens.LensEffects(tilt=False, offset=False, blur=False,
                                                     noise=False))[0] - [256, 240]
    r_d = np.linalg.norm(distorted)
    r = r_d
    for _ in range(50):  # fixed-point inversion
        r = r_d / (1 + lens.K1 * r**2 + lens.K2 * r**4)
    assert r == pytest.approx(np.linalg.norm(ideal), abs=1e-6)
    assert r_d > np.linalg.norm(ideal)  # k1 > 0 pushes points outwards


def synthetic(centre, radius):
    image = np.zeros((480, 512), np.uint8)
    cv2.circle(image, (round(256 + centre[0]), round(240 + centre[1])), radius, 255,
               -1)
    return Frame(t=0.0, image=image, sequence=0)


def test_blob_features_are_exact_on_synthetic_images():
    blob = find_blob(synthetic((40, -25), 30))
    assert blob.visible and blob.complete
    assert blob.x == pytest.approx(40, abs=0.01) and blob.y == pytest.approx(-25, abs=0.01)
    assert blob.area == pytest.approx(math.pi * 30**2, rel=0.02)
    windowed = find_blob(synthetic((40, -25), 30), window=(35, -20, 60))
    assert (windowed.x, windowed.y, windowed.area) == pytest.approx(
        (blob.x, blob.y, blob.area))
    assert not find_blob(Frame(t=0, image=np.zeros((480, 512), np.uint8), sequence=0)).visible
    assert not find_blob(synthetic((250, 0), 30)).complete  # cut by the image border
    assert not find_blob(synthetic((40, -25), 30), window=(-200, 200, 20)).visible


def ideal_plant():
    """An OSCAR plant with every lens effect and the positioning error switched off."""
    return OscarPlant(tilt=False, offset=False, distortion=False, blur=False, noise=False,
                      positioning_error=0.0)


def test_the_camera_sees_the_object_at_the_centre_from_straight_above():
    plant = ideal_plant()
    plant.place_object(0.8, 0.1)
    plant.place_robot(inverse_kinematics([0.8, 0.1, 0.3]))
    blob = find_blob(plant.frame())
    assert abs(blob.x) < 0.5 and abs(blob.y) < 0.5
    # within the anti-aliased edge (half a pixel of the 58 px radius)
    assert blob.area == pytest.approx(math.pi * 0.025**2 * lens.FOCAL**2 / 0.3**2, rel=0.03)
    plant.close()


def test_set_points_interrupt_the_motion_and_limits_hold():
    generator = TrajectoryGenerator(np.zeros(1), np.array([1.0]), accel_time=0.2)
    generator.set_target(np.array([1.0]))
    speeds = []
    for _ in range(20):
        generator.tick()
        speeds.append(generator.dq[0])
    assert generator.dq[0] > 0.5
    generator.set_target(np.array([-0.5]))  # interrupt: turn back at once
    for _ in range(400):
        previous = generator.dq[0]
        generator.tick()
        speeds.append(generator.dq[0])
        # a = 5 rad/s²; arriving snaps the last step (at most twice that)
        assert abs(generator.dq[0] - previous) <= 2 * 5.0 * INTERRUPT + 1e-12
    assert generator.settled and generator.q[0] == -0.5
    assert max(abs(v) for v in speeds) <= 1.0


def test_acceleration_commands_integrate_exactly_and_are_checked():
    from handeye_hal.errors import SafetyLimitError
    from handeye_hal.types import CommandMode, JointCommand

    plant = ideal_plant()
    robot = plant.devices.robot
    robot.activate()
    assert CommandMode.ACCELERATION in robot.command_modes
    q0 = plant.trajectory.q.copy()
    a = np.array([0.4, -0.3, 0.2])
    robot.command(JointCommand(CommandMode.ACCELERATION, a))
    for _ in range(5):  # any control period: 40 ms is 3.2 interrupts
        plant.step(0.04)
    np.testing.assert_allclose(plant.trajectory.q, q0 + 0.5 * a * 0.2**2, atol=1e-12)
    np.testing.assert_allclose(robot.read_state().dq, a * 0.2, atol=1e-12)
    snapshot = plant.get_state()  # the mode is part of the state
    plant.step(0.04)
    after = plant.trajectory.q.copy()
    plant.set_state(snapshot)
    plant.step(0.04)
    np.testing.assert_array_equal(plant.trajectory.q, after)
    with pytest.raises(SafetyLimitError, match=r"acceleration set-point .* above the limit"):
        robot.command(JointCommand(CommandMode.ACCELERATION, np.array([0.0, 6.0, 0.0])))
    robot.command(JointCommand(CommandMode.ACCELERATION, np.array([0.0, 0.0, 5.0])))
    for _ in range(100):  # a joint driven into the end of its range stops there
        plant.step(0.04)
    assert plant.trajectory.q[2] == pytest.approx(3.4) and plant.trajectory.dq[2] == 0.0
    target = inverse_kinematics([0.8, 0.0, 0.3])
    robot.command(JointCommand(CommandMode.POSITION, target))  # back to set-points
    assert plant.trajectory.commanded is None
    plant.close()


def test_a_start_in_motion_keeps_its_acceleration_until_commanded():
    plant = ideal_plant()
    q = inverse_kinematics([0.8, 0.0, 0.3])
    plant.place_robot(q, dq=np.array([0.1, 0.0, 0.0]), acceleration=np.array([0.0, 0.5, 0.0]))
    plant.step(0.1)
    np.testing.assert_allclose(plant.trajectory.q - q, [0.01, 0.5 * 0.5 * 0.01, 0.0],
                               atol=1e-12)
    plant.close()


def test_the_noise_level_scales_the_position_noise():
    spreads = []
    for level in (1.0, 4.0):
        plant = OscarPlant(positioning_error=0.0, noise_level=level)
        plant.place_object(0.8, 0.0)
        plant.place_robot(inverse_kinematics([0.8, 0.0, 0.3]))
        xs = []
        for _ in range(60):
            plant.step(0.04)
            xs.append(find_blob(plant.frame()).x)
        spreads.append(np.std(xs))
        plant.close()
    assert spreads[1] / spreads[0] == pytest.approx(4.0, rel=0.35)
    with pytest.raises(ConfigError, match="noise_level"):
        OscarPlant(noise_level=-1.0)


def test_positioning_task_runs_and_records_every_step(tmp_path):
    scenario = load_scenario(SCENARIOS / "oscar-positioning.toml",
                             ["task.goals=12", "task.last=10"])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    m = result.metrics
    assert result.status == "completed" and m["goals_done"] == 12
    for k in (1, 2, 3):
        assert 0 < m[f"error_step{k}_m"] < 1.0
    assert (tmp_path / "run" / "plots" / "positioning_errors.png").exists()


def test_a_goal_left_early_keeps_its_last_error_for_the_remaining_steps(tmp_path):
    # one move, then the controller stops (it judged the goal reached): the error after that
    # move counts for steps 2 and 3 too; scored from the log alone
    from handeye_hal.runlog import RunLog
    from handeye_hal.signals import qualified
    from handeye_hal.types import Command, JointState, Observation, Reference
    from handeye_plants.oscar.scoring import error_table
    from handeye_plants.oscar.task import PositioningTask

    plant = OscarPlant()
    perception = blob_perception()
    task = PositioningTask(goals=3, steps=3, timeout=1.0)
    task.reset(camera_rig(plant, 0.04, perception), np.random.default_rng(0), plant, perception)
    rows = []
    for k in range(1, 40):
        t = 0.04 * k
        task.direct(t)
        joints = JointState(t=t, q=plant.trajectory.q.copy(),
                            dq=np.full(3, 0.1 if k == 1 else 0.0))
        task.judge(Observation(t=t, joints=joints), Reference(t=t), Command(),
                   {"tool_position": plant.tool_pose()[:3, 3]})
        values = task.diagnostics()
        rows.append(np.concatenate([np.ravel(values[s.name]) for s in task.signals()]))
    assert task.diagnostics()["goal"] >= 1
    log = RunLog(qualified("task", task.signals()), np.array(rows))
    distance, lateral = error_table(log, 3)
    first = distance[0]
    assert np.isfinite(first[0]) and np.all(first == first[0])
    assert np.all(lateral[0] == lateral[0][0])
    plant.close()


@pytest.mark.slow
def test_the_controller_learns_to_position_within_150_goals(tmp_path):
    scenario = load_scenario(SCENARIOS / "oscar-positioning.toml",
                             ["task.goals=150", "task.last=50"])
    m = run_scenario(scenario, tmp_path / "run", progress=False).metrics
    # from starts 5-20 cm above and up to 8 cm beside the grasp position (10 mm and 8 mm
    # after 150 goals; 5 and 4 mm after 800)
    assert m["error_step1_m"] < 0.02 and m["error_step2_m"] < 0.015
    assert m["error_step2_m"] < m["error_step1_m"]


def test_the_goal_image_is_what_the_camera_sees_from_the_grasp_position():
    from handeye_plants.oscar.task import PositioningTask

    plant = OscarPlant()
    perception = blob_perception()
    task = PositioningTask(goals=2)
    task.reset(camera_rig(plant, 0.04, perception), np.random.default_rng(0), plant, perception)
    task.direct(0.0)  # the goal image is measured with the first goal
    reference = task.reference(0.0)
    (x_d, y_d), area_d = reference["goal_position"], reference["goal_area"]
    assert math.hypot(x_d, y_d) > 40  # the optical-centre offset: not the image centre
    for x, y in ((0.7, 0.2), (0.85, -0.3)):
        plant.place_object(x, y)
        plant.place_robot(inverse_kinematics([x, y, task.grasp_height]))
        seen = find_blob(plant.frame())
        assert (seen.x, seen.y) == pytest.approx((x_d, y_d), abs=3.0)  # px
        assert seen.area == pytest.approx(area_d, rel=0.02)
    plant.close()


def eye_in_hand(plant, **params):
    """An eye-in-hand controller on ``plant`` with a blob perceiver, reset with seed 0."""
    from handeye_controllers.eye_in_hand import EyeInHandController

    perception = blob_perception()
    controller = EyeInHandController(camera_rig(plant, 0.04, perception), **params)
    controller.reset(np.random.default_rng(0))
    controller.perception = perception  # for approach()
    return controller


def test_null_samples_initialise_the_hypercube():
    plant = OscarPlant()
    with_null = eye_in_hand(plant, null_samples=True)
    x, y = with_null.bank.learners[0].memory.arrays()
    assert len(x) > 20 and np.all(x[:, :3] == 0) and np.all(y == 0)
    assert len(eye_in_hand(plant, null_samples=False).bank.learners[0].memory) == 0
    plant.close()


def test_different_seeds_give_different_initial_weights():
    from handeye_controllers.eye_in_hand import EyeInHandController

    plant = OscarPlant()
    perception = blob_perception()
    rig = camera_rig(plant, 0.04, perception)
    weights = []
    for seed in (1, 1, 2):
        controller = EyeInHandController(rig)
        controller.reset(np.random.default_rng(seed))
        weights.append(controller.bank.learners[0].published)
    np.testing.assert_array_equal(weights[0], weights[1])
    assert not np.array_equal(weights[0], weights[2])
    plant.close()


def approach(controller, plant, moves):
    """Let ``controller`` make ``moves`` moves on ``plant``, each finished before the next."""
    from handeye_hal.types import JointState, Observation, Reference

    reference = Reference(t=0.0, fields={"goal_position": (0.0, 0.0), "goal_area": 11000.0})
    made = 0
    while made < moves:
        plant.step(0.04)  # a new frame, exposed at rest
        q = plant.trajectory.q.copy()
        observation = with_features(
            Observation(t=plant.time, frame=plant.frame(),
                        joints=JointState(t=plant.time, q=q, dq=np.zeros(3))),
            controller.perception)
        command = controller.step(observation, reference)
        assert command.joints is not None, "the goal was reached before the last move"
        plant.place_robot(command.joints.values)  # the move, finished at once
        made += 1
    return made


def test_every_pair_of_rests_of_an_approach_is_a_learning_sample():
    from handeye_controllers.eye_in_hand import STEP_SCALE

    def samples_after_three_moves(combine):
        plant = ideal_plant()
        plant.place_object(0.8, 0.0)
        plant.place_robot(inverse_kinematics([0.85, 0.05, 0.45]))
        controller = eye_in_hand(plant, null_samples=False, exploration=0.02,
                                 combine_moves=combine, granularity=(10000,), tolerance=0.1)
        # an untrained network's moves could lose the object: small random moves instead
        controller.bank.learners[0].set_weights(np.zeros(controller.network.n_weights))
        rests = [plant.trajectory.q.copy()]
        for _ in range(3):
            approach(controller, plant, 1)
            rests.append(plant.trajectory.q.copy())
        approach(controller, plant, 1)  # sees where the third move ended
        _, y = controller.bank.learners[0].memory.arrays()
        plant.close()
        return rests, y * STEP_SCALE

    rests, moves = samples_after_three_moves(combine=True)
    expected = [rests[j] - rests[i] for j in range(1, 4) for i in range(j)]
    assert len(moves) == 6  # n(n−1)/2 forward pairs of four rests
    for move in expected:  # θ[0] → θ[3] is among them, and so on
        assert np.min(np.abs(moves - move).max(axis=1)) < 1e-12
    _, consecutive = samples_after_three_moves(combine=False)
    assert len(consecutive) == 3


def test_the_learned_state_round_trips_and_rebins_into_coarser_bins(tmp_path):
    plant = ideal_plant()
    plant.place_object(0.8, 0.0)
    plant.place_robot(inverse_kinematics([0.85, 0.05, 0.45]))
    trained = eye_in_hand(plant, exploration=0.02, tolerance=0.1)
    trained.bank.learners[0].set_weights(np.zeros(trained.network.n_weights))
    approach(trained, plant, 4)
    trained.save_learned(tmp_path / "learned")
    x, y, quality = trained.bank.learners[0].memory.contents()

    same = eye_in_hand(plant)
    same.load_learned(tmp_path / "learned")
    np.testing.assert_array_equal(same.bank.learners[0].published,
                                  trained.bank.learners[0].published)
    x2, y2, quality2 = same.bank.learners[0].memory.contents()
    assert sorted(map(tuple, np.hstack([x2, y2]))) == sorted(map(tuple, np.hstack([x, y])))
    assert sorted(quality2) == sorted(quality)

    coarse = eye_in_hand(plant, granularity=(2,))
    coarse.load_learned(tmp_path / "learned")
    memory = coarse.bank.learners[0].memory
    cells = {memory.cell(row) for row in x}
    assert len(memory) == len(cells) < len(x)  # one sample per coarse cell
    with pytest.raises(ConfigError, match="hidden"):
        eye_in_hand(plant, hidden=10).load_learned(tmp_path / "learned")
    with pytest.raises(ConfigError, match="2 learners"):
        two = eye_in_hand(plant, granularity=(4, 8))
        two.save_learned(tmp_path / "two")
        eye_in_hand(plant, granularity=(4, 8, 16)).load_learned(tmp_path / "two")
    plant.close()


def test_a_run_saves_its_learned_state_and_the_next_starts_from_it(tmp_path):
    overrides = ["task.goals=4", "task.last=4", "controller.null_samples=false"]
    scenario = load_scenario(SCENARIOS / "oscar-positioning.toml", overrides)
    run_scenario(scenario, tmp_path / "first", progress=False)
    assert (tmp_path / "first" / "learned" / "state.npz").is_file()
    learned = load_log(tmp_path / "first")["ctrl.samples"][-1]
    assert learned > 0
    run_scenario(scenario, tmp_path / "second", progress=False,
                 learned=tmp_path / "first" / "learned")
    assert load_log(tmp_path / "second")["ctrl.samples"][0] == learned
    manifest = json.loads((tmp_path / "second" / "manifest.json").read_text())
    assert manifest["learned_from"] == str((tmp_path / "first" / "learned").resolve())
    with pytest.raises(ConfigError, match="no learned state"):
        run_scenario(scenario, tmp_path / "third", progress=False, learned=tmp_path)


def test_the_task_waits_for_the_controller_to_see_the_last_move(tmp_path):
    # the next goal is placed no sooner than `settle` after the last move of a goal ended,
    # and only in the next tick's direct stage, so the controller sees where it ended
    scenario = load_scenario(SCENARIOS / "oscar-positioning.toml",
                             ["task.goals=6", "task.settle=0.2", "task.timeout=4.0"])
    run_scenario(scenario, tmp_path / "run", progress=False)
    log = load_log(tmp_path / "run")
    t, goal, done = log["t"], log["task.goal"], log["task.goal_done"] > 0
    ended = np.all(np.isfinite(log["task.error"]), axis=1)
    for g in range(5):
        last_move = t[ended & (goal == g)].max()
        left = t[done & (goal == g)][0]
        assert left - last_move >= 0.2 - 1e-9
        assert t[goal == g + 1].min() > left  # placed at the next tick, before sensing


def test_old_samples_age_out_when_asked():
    plant = OscarPlant()
    ageing = eye_in_hand(plant, max_age=30)  # forgets after 30 newer offers
    seeded = eye_in_hand(plant)
    assert len(ageing.bank.learners[0].memory) < len(seeded.bank.learners[0].memory)  # > 30 seeds
    with pytest.raises(ConfigError, match="max_age"):
        eye_in_hand(plant, max_age=-1)
    plant.close()


def test_recovery_counts_the_goals_until_the_error_is_back():
    from handeye_plants.oscar.scoring import recovery

    before = np.full(50, 0.010)  # 10 mm before the turn
    after = np.r_[np.full(30, 0.040), np.full(40, 0.012)]  # 4 cm, then back to 12 mm
    # the first 10-goal window whose mean is at most 1.5 × 10 mm: one goal at 40 mm and
    # nine at 12 mm (14.8 mm), starting 29 goals after the turn (two and eight: 17.6 mm)
    assert recovery(np.r_[before, after], 50) == 29
    assert math.isnan(recovery(np.r_[before, np.full(40, 0.04)], 50))  # never back


@pytest.mark.slow
def test_camera_rotation_is_applied_and_recovery_is_measured(tmp_path):
    scenario = load_scenario(SCENARIOS / "oscar-camera-rotation.toml",
                             ["task.goals=60", "task.rotate_after=30", "task.last=20"])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    recovered = result.metrics["goals_to_recover_fine"]
    # early in learning the error before the turn is large, so it is back within the run
    assert 0 <= recovered <= 20
    bad = load_scenario(SCENARIOS / "oscar-camera-rotation.toml",
                        ["task.goals=8", "task.rotate_after=9"])
    with pytest.raises(ConfigError, match=r"task\.rotate_after"):
        build(bad)


def test_a_rotated_camera_turns_the_image():
    plant = ideal_plant()
    plant.place_object(0.85, 0.0)
    plant.place_robot(inverse_kinematics([0.8, 0.0, 0.3]))
    before = find_blob(plant.frame())
    plant.adjust("camera_rotation", math.radians(45))
    after = find_blob(plant.frame())
    angle = math.atan2(after.y, after.x) - math.atan2(before.y, before.x)
    assert math.degrees(angle) % 360 == pytest.approx(315, abs=0.5)  # turned by 45°
    assert math.hypot(after.x, after.y) == pytest.approx(math.hypot(before.x, before.y),
                                                         abs=0.5)
    plant.close()


def test_icann_2d_trials_complete(tmp_path):
    result = run_scenario(load_scenario(SCENARIOS / "oscar-2d.toml"), tmp_path / "run",
                          progress=False)
    m = result.metrics
    assert result.status == "completed"
    for key in ("cycles_to_first_reach", "moves_second_trial",
                "cycles_to_reach_after_rotation", "moves_after_rotation"):
        assert 0 < m[key] < 60, (key, m[key])
    assert m["moves_second_trial"] <= m["cycles_to_first_reach"]  # it has learned


def test_every_icann_trial_starts_from_home_with_the_object_in_one_place():
    from handeye_hal.types import Command, JointState, Observation, Reference
    from handeye_plants.oscar.task2d import Icann2DTask

    plant = OscarPlant(altitude=0.35, tilt=False, offset=False, distortion=False,
                       blur=False, noise=False, positioning_error=0.0)
    task = Icann2DTask()
    task.reset(plant.devices.describe(0.04), np.random.default_rng(0), plant)
    home = plant.trajectory.q.copy()
    assert plant.tool_pose()[2, 3] == pytest.approx(0.35, abs=1e-6)  # home is at altitude
    task.direct(0.0)
    place = plant.object.copy()
    for trial in (1, 2, 3):
        plant.place_robot(home + np.array([0.1 * trial, 0.0, -0.05]))  # wherever it went
        plant.place_object(*plant.tool_pose()[:2, 3])  # ... it ended above the object
        plant.step(0.04)
        joints = JointState(t=plant.time, q=plant.trajectory.q[[0, 2]], dq=np.zeros(2))
        task.judge(Observation(t=plant.time, joints=joints, frame=plant.frame()),
                   Reference(t=plant.time), Command(), plant.truth())
        task.direct(plant.time)  # the next trial is set up before the next tick is sensed
        assert task.diagnostics()["trial"] == trial
        np.testing.assert_allclose(plant.trajectory.q, home, atol=1e-12)
        np.testing.assert_allclose(plant.object, place, atol=1e-12)
    plant.close()


def test_constant_altitude_robot_keeps_the_hand_height():
    plant = OscarPlant(altitude=0.35, positioning_error=0.0)
    robot = plant.devices.robot
    with robot:
        assert robot.joint_names == ("j1", "j3")
        from handeye_hal.types import CommandMode, JointCommand

        for q in ([0.1, 2.7], [-0.2, 3.0]):
            robot.command(JointCommand(CommandMode.POSITION, np.array(q)))
            for _ in range(150):
                plant.step(0.04)
            assert plant.tool_pose()[2, 3] == pytest.approx(0.35, abs=1e-6)
    plant.close()


def test_exact_coverage_renders_the_disc_area_smoothly():
    """With exact coverage the grey-level area follows the projected disc to a few
    hundredths of a per cent from frame to frame; OpenCV's anti-aliased fill does not."""
    plain = dict(tilt=False, offset=False, distortion=False, noise=False)
    rng = np.random.default_rng(0)

    def relative_errors(exact: bool) -> np.ndarray:
        effects = lens.LensEffects(**plain, exact_coverage=exact)
        errors = []
        for k in range(40):  # the camera sinks 0.3 mm and slides 0.2 mm per frame
            pose = np.eye(4)
            pose[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down
            pose[:3, 3] = [0.7 + 0.0002 * k, 0.0, 0.2 - 0.0003 * k]
            image = lens.render(pose, np.array([0.7, 0.0]), 0.01, effects, rng)
            area = find_blob(Frame(t=0.0, image=image, sequence=k), grey=True).area
            errors.append(area / (math.pi * (lens.FOCAL * 0.01 / pose[2, 3])**2) - 1)
        return np.array(errors)

    exact, antialiased = relative_errors(True), relative_errors(False)
    assert np.std(np.diff(exact, 2)) < 1e-3 < np.std(np.diff(antialiased, 2))
    assert abs(np.mean(exact)) < 0.005  # the 96-gon's area, within its blur and 8 bits


def test_a_rim_projected_to_nan_draws_nothing():
    effects = lens.LensEffects(noise=False, exact_coverage=True)
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = [0.7, 0.0, np.nan]
    image = lens.render(pose, np.array([0.7, 0.0]), 0.01, effects, np.random.default_rng(0))
    assert image.max() == image.min()
