"""Any arm from its description (Simderella's simmel): the arm plant on OSCAR-6's DH table
is the built-in OSCAR, a published URDF (example-robot-data's UR5 and Panda) reads as
yourdfpy reads it, its level joints keep the hand camera looking down, its hand reaches
what the task asks, its fixed cameras look where they are told, and bad set-ups are
refused naming what is wrong."""

from __future__ import annotations

import math

import numpy as np
import pytest

from handeye_hal.errors import ConfigError
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario
from handeye_plants.arm import ArmPlant, load_urdf
from handeye_plants.arm.plant import look_at
from handeye_plants.arm.urdf import resolve_package
from handeye_plants.oscar import OscarPlant
from handeye_plants.oscar.kinematics import tool_pose

from ..conftest import SCENARIOS

yourdfpy = pytest.importorskip("yourdfpy", reason="the URDF reader needs the extra `urdf`")

UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
OSCAR = {"dh": "oscar6", "controlled": ("joint1", "joint2", "joint3"), "level": ("joint5",),
         "lower": (-1.5, -1.5, 1.2), "upper": (1.5, 0.3, 3.4), "home": (0.0, -0.81, 2.84)}
UR5_ARM = {"urdf": UR5, "tip": "tool0",
           "controlled": ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"),
           "level": ("wrist_1_joint",), "hold": {"wrist_2_joint": -math.pi / 2},
           "lower": (-1.5, -2.4, 0.5), "upper": (1.5, -0.7, 2.6),
           "home": (-0.22, -1.57, 1.52)}


@pytest.fixture
def made():
    """Builds plants and closes them after the test."""
    plants = []

    def make(factory=ArmPlant, **options):
        plants.append(factory(**options))
        return plants[-1]

    yield make
    for plant in plants:
        plant.close()


def _published(url: str) -> str:
    path = resolve_package(url) if url.startswith("package://") else None
    if path is None or not path.is_file():
        pytest.skip("example-robot-data is not installed (test extra of handeye-plants)")
    return str(path)


def test_oscar_from_its_dh_table_is_the_built_in_oscar(made):
    arm = made(**OSCAR)
    rng = np.random.default_rng(3)
    for q in rng.uniform(arm.lower, arm.upper, (50, 3)):
        arm.place_robot(q)
        # joint 5 solved to look down is OSCAR's θ5 = π − θ2 − θ3
        np.testing.assert_allclose(arm.camera_pose(), tool_pose(q), rtol=0, atol=1e-12)
    oscar = made(OscarPlant)
    for position in ([0.8, 0.0, 0.3], [0.7, 0.2, 0.45], [0.9, -0.3, 0.35]):
        arm.place_hand(position)
        oscar.place_hand(position)
        np.testing.assert_allclose(arm.trajectory.q, oscar.trajectory.q, atol=1e-9)
        np.testing.assert_allclose(arm.camera_pose()[:3, 3], position, atol=1e-9)


def test_the_arms_set_points_and_errors_are_oscars(made):
    arm = made(**OSCAR, positioning_error=math.radians(0.25), noise=False)
    oscar = made(OscarPlant, noise=False)
    arm.reset(5)
    oscar.reset(5)
    for target in ([0.1, -0.9, 2.7], [-0.3, -0.6, 2.5]):
        arm.set_target(np.array(target))
        oscar.set_target(np.array(target))
        for _ in range(40):
            arm.step(0.04)
            oscar.step(0.04)
            np.testing.assert_allclose(arm.camera_pose(), oscar.camera_pose(), atol=1e-12)
    np.testing.assert_array_equal(arm.frame().image, oscar.frame().image)


@pytest.mark.parametrize("url, tip", [(UR5, "tool0"), (PANDA, "panda_hand_tcp")])
def test_a_published_urdf_reads_as_yourdfpy_reads_it(url, tip):
    path = _published(url)
    chain = load_urdf(url, tip)
    reference = yourdfpy.URDF.load(path, load_meshes=False)
    assert chain.link_names[-1] == tip and chain.n_joints in (6, 7)
    rng = np.random.default_rng(1)
    for q in rng.uniform(-3, 3, (30, chain.n_joints)):
        config = dict(zip(chain.joint_names, q, strict=True))
        reference.update_cfg(config)
        np.testing.assert_allclose(chain.forward(q), reference.get_transform(tip, chain.base),
                                   rtol=0, atol=1e-12)


def test_the_level_joint_keeps_a_ur5s_camera_down_and_the_hand_reaches_its_place(made):
    _published(UR5)
    arm = made(**UR5_ARM, positioning_error=math.radians(0.25))
    arm.reset(2)
    arm.set_target(np.array([0.4, -1.2, 1.2]))
    for _ in range(60):
        arm.step(0.04)
        axis = arm.camera_pose()[:3, 2]
        assert axis[2] < -math.cos(2 * math.radians(0.25)) - 1e-12  # down, within its error
    arm.place_hand([0.5, 0.0, 0.3])  # the wrist keeps its last set-point's error, as OSCAR's
    assert 1e-5 < np.linalg.norm(arm.camera_pose()[:3, 3] - [0.5, 0.0, 0.3]) < 1e-3
    arm.reset(2)
    for position in ([0.5, 0.0, 0.3], [0.45, 0.25, 0.5], [0.6, -0.2, 0.35]):
        arm.place_hand(position)
        np.testing.assert_allclose(arm.camera_pose()[:3, 3], position, atol=1e-6)
        np.testing.assert_allclose(arm.camera_pose()[:3, 2], [0, 0, -1], atol=1e-6)
    with pytest.raises(ValueError, match="out of the arm's reach"):
        arm.place_hand([1.5, 0.0, 0.3])


def test_a_fixed_camera_looks_where_it_is_told(made):
    arm = made(**OSCAR, noise=False, tilt=False, offset=False, distortion=False,
                   fixed_cameras=((1.2, 0.5, 1.0, 0.8, 0.1, 0.0),), camera="fixed1")
    arm.place_object(0.8, 0.1)
    pose = look_at(np.array([1.2, 0.5, 1.0]), np.array([0.8, 0.1, 0.0]))
    np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-12)
    camera = arm.devices.camera
    camera.activate()
    image = camera.capture().image
    ys, xs = np.nonzero(image > 128)
    assert xs.size > 50
    # the disc's centre projects near the image's centre
    assert abs(xs.mean() - image.shape[1] / 2) < 3 and abs(ys.mean() - image.shape[0] / 2) < 3
    assert "fixed1" in arm.poses() and "link/link6" in arm.poses()


def test_the_ur5_positioning_scenario_sees_the_goal_as_oscar_does(tmp_path):
    _published(UR5)
    scenario = load_scenario(SCENARIOS / "ur5-positioning.toml",
                             ["task.goals=6", "task.last=3", "duration=60"])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    assert result.status == "completed" and result.metrics["goals_done"] == 6
    # the same lens 0.3 m above the disc: the goal image of OSCAR's run (46.9, −32.4) px,
    # 11225 px²
    assert abs(result.metrics["goal_x_px"] - 46.9) < 1.0
    assert abs(result.metrics["goal_y_px"] + 32.4) < 1.0
    assert abs(result.metrics["goal_area_px"] - 11225) < 150


@pytest.mark.parametrize("change, message", [
    ({"urdf": UR5}, "exactly one"),
    ({"dh": ""}, "exactly one"),
    ({"controlled": ("joint1", "joint9")}, "'joint9' not a joint of OSCAR-6"),
    ({"level": ("joint3",)}, "one of controlled, level and hold"),
    ({"hold": {"joint5": 0.1}}, "one of controlled, level and hold"),
    ({"hold": {"joint4": "up"}}, "hold.joint4: expected a finite number"),
    ({"lower": (), "upper": ()}, "need finite ranges"),
    ({"home": (0.0, -0.81, 9.0)}, "home .* outside the range"),
    ({"level": ()}, None),
    ({"hold": {"joint4": 1.0}}, "cannot turn the hand camera straight down"),
    ({"camera_link": "link9"}, "'link9' is not a link of OSCAR-6"),
    ({"fixed_cameras": ((0, 0, 1, 0, 0, 0),) * 3}, "at most two fixed cameras"),
    ({"fixed_cameras": ((0, 0, 1, 0, 0, 1),)}, "other than its position"),
    ({"camera": "fixed2"}, "'hand' or one of the fixed cameras"),
])
def test_a_bad_arm_is_refused_naming_what_is_wrong(change, message):
    options = {**OSCAR, **change}
    if message is None:  # without a level joint the camera is simply not kept down
        ArmPlant(**options).close()
        return
    with pytest.raises(ConfigError, match=message):
        ArmPlant(**options)


def test_a_pose_the_level_joints_cannot_level_is_refused(made):
    """With joint 4 controlled too, OSCAR's joint 5 alone cannot keep the camera down once
    joint 4 turns: the plant says so instead of pointing the camera elsewhere."""
    arm = made(**{**OSCAR, "controlled": ("joint1", "joint2", "joint3", "joint4"),
                  "lower": (-1.5, -1.5, 1.2, -1.5), "upper": (1.5, 0.3, 3.4, 1.5),
                  "home": (0.0, -0.81, 2.84, 0.0)})
    arm.place_robot(np.array([0.0, -0.81, 2.84, 1.0]))
    with pytest.raises(ConfigError, match=r"cannot turn the hand camera straight down at "
                                          r"joint1, joint2, joint3, joint4 = .* \(off by 49"):
        arm.camera_pose()


def test_a_missing_urdf_or_package_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match="no package 'no-such-robots'"):
        ArmPlant(urdf="package://no-such-robots/arm.urdf")
    with pytest.raises(ConfigError, match="no such file"):
        ArmPlant(urdf=str(tmp_path / "arm.urdf"))
    (tmp_path / "bad.urdf").write_text("this is no XML")
    with pytest.raises(ConfigError, match="cannot be read"):
        ArmPlant(urdf=str(tmp_path / "bad.urdf"))
    (tmp_path / "cut.urdf").write_text("<robot name='x'><link name='a'>")  # read, recovered
    with pytest.raises(ConfigError, match="no movable joint between its root 'a'"):
        ArmPlant(urdf=str(tmp_path / "cut.urdf"))
    _published(UR5)
    with pytest.raises(ConfigError, match="has no link 'hand'"):
        ArmPlant(urdf=UR5, tip="hand")
