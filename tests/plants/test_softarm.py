"""Physics and interface tests of the SoftArm plant (short simulations)."""

import math

import numpy as np
import pytest

from handeye_hal.errors import ConfigError, SafetyLimitError, SimulationDivergedError
from handeye_hal.tasks.pressure import branch_gap
from handeye_plants.softarm import SoftArmPlant
from handeye_plants.softarm.parameters import GRIPPER_DEPTH, JOINTS, gripper_position

SUPPLY = 6.0e5


def settle(plant, p, seconds, dt=0.02):
    plant.command_pressures(np.asarray(p, dtype=float))
    for _ in range(round(seconds / dt)):
        plant.step(dt)
    return plant.truth()["q"]


def deg(x):
    return np.degrees(x)


@pytest.fixture
def arm():
    plant = SoftArmPlant(joints=1, creep=False)
    yield plant
    plant.close()


def test_equal_pressures_hold_the_hanging_equilibrium(arm):
    q = settle(arm, [2.2e5, 2.2e5], 3.0)
    assert abs(deg(q[0])) < 1e-6


def test_more_agonist_pressure_turns_the_joint_positive():
    for active in ([1], [2]):
        plant = SoftArmPlant(active_joints=tuple(active), creep=False, hysteresis=False)
        up = settle(plant, [2.7e5, 1.7e5], 4.0)[0]
        plant.reset(0)
        down = settle(plant, [1.7e5, 2.7e5], 4.0)[0]
        assert up > math.radians(3) and down < -math.radians(3), (active, up, down)
        plant.close()


def test_gravity_and_payload_pull_the_arm_back():
    # j1 rotates about the vertical and feels no gravity; j2 lifts the arm against it.
    j1 = SoftArmPlant(active_joints=(1,), creep=False, hysteresis=False)
    j2 = SoftArmPlant(active_joints=(2,), creep=False, hysteresis=False)
    p = [2.7e5, 1.7e5]
    free, loaded = settle(j1, p, 4.0)[0], settle(j2, p, 4.0)[0]
    j2.set_payload(3.0)
    with_payload = settle(j2, p, 4.0)[0]
    assert 0 < with_payload < loaded
    assert loaded > 0 and free > 0
    j1.close()
    j2.close()


def test_stiffness_grows_with_total_pressure():
    drops = []
    for total in (3.0e5, 5.6e5):
        plant = SoftArmPlant(joints=1, creep=False, hysteresis=False)
        p = [total / 2 + 0.6e5, total / 2 - 0.6e5]
        before = settle(plant, p, 4.0)[0]
        plant.set_payload(3.0)
        after = settle(plant, p, 4.0)[0]
        drops.append(before - after)
        plant.close()
    assert drops[0] > 0 and drops[1] > 0
    assert drops[1] < 0.8 * drops[0]  # the stiffer joint gives way less under the payload


def sweep_gap(plant, cycle, amplitude=3.0e5, total=4.4e5, dt=0.02):
    """θ-against-Δp gap [deg] of one triangle cycle of `cycle` seconds, after one warm-up."""
    n = round(cycle / dt)
    phase = np.arange(n) / n
    tri = np.where(phase < 0.25, 4 * phase, np.where(phase < 0.75, 2 - 4 * phase, 4 * phase - 4))
    dp, theta = [], []
    for repeat in range(2):
        for x in tri:
            plant.command_pressures(np.array([total / 2 + amplitude * x / 2,
                                              total / 2 - amplitude * x / 2]))
            plant.step(dt)
            if repeat:
                dp.append(amplitude * x)
                theta.append(deg(plant.truth()["q"][0]))
    return branch_gap(np.array(dp), np.array(theta))


def test_hysteresis_loop_is_positive_and_widens_with_rate():
    plant = SoftArmPlant(joints=1, creep=False)
    slow = sweep_gap(plant, 20.0)
    plant.reset(0)
    fast = sweep_gap(plant, 2.0)
    plant.close()
    assert slow > 1.0  # degrees, present even slowly (direction memory)
    assert fast > 1.5 * slow


def test_the_hysteresis_switch_removes_the_direction_memory():
    gaps = []
    for hysteresis in (True, False):
        plant = SoftArmPlant(joints=1, creep=False, hysteresis=hysteresis)
        gaps.append(sweep_gap(plant, 20.0))  # what remains without it is the dynamic lag
        plant.close()
    assert gaps[0] > gaps[1] + 1.0


def test_creep_is_present_and_bounded():
    plant = SoftArmPlant(joints=1)
    q_settled = settle(plant, [2.8e5, 1.6e5], 10.0)[0]
    q_later = settle(plant, [2.8e5, 1.6e5], 60.0)[0]
    creep = deg(q_later - q_settled)
    assert 0.15 < creep < 1.5  # keeps settling in the direction of the step, slowly
    plant.close()
    no_creep = SoftArmPlant(joints=1, creep=False)
    a = settle(no_creep, [2.8e5, 1.6e5], 10.0)[0]
    b = settle(no_creep, [2.8e5, 1.6e5], 60.0)[0]
    assert abs(deg(b - a)) < 0.02
    no_creep.close()


def test_thermal_drift_moves_the_pressure_position_relation(arm):
    base = settle(arm, [2.4e5, 2.0e5], 4.0)[0]
    arm.set_thermal_offset(0.01)
    drifted = settle(arm, [2.4e5, 2.0e5], 4.0)[0]
    assert deg(drifted - base) > 0.5


def test_setpoints_are_quantised_to_11_bits(arm):
    valves = arm.devices.valves
    with valves:
        valves.set_pressures([123456.7, 234567.8])
        settle_steps = 100
        for _ in range(settle_steps):
            arm.step(0.02)
        p = valves.read_pressures().p
    quantum = SUPPLY / 2047
    np.testing.assert_allclose(p / quantum, np.round(p / quantum), atol=1e-9)
    np.testing.assert_allclose(p, [round(123456.7 / quantum) * quantum,
                                   round(234567.8 / quantum) * quantum], atol=1e-6)


def test_bad_setpoints_are_rejected_with_a_clear_error(arm):
    valves = arm.devices.valves
    with valves:
        for bad, match in (([math.nan, 1e5], "finite"), ([-1.0, 1e5], "outside"),
                           ([7e5, 1e5], r"outside \[0, 600000\] Pa for channel 'j2.agonist'")):
            with pytest.raises(SafetyLimitError, match=match):
                valves.set_pressures(bad)


def test_reset_is_deterministic_and_seeded():
    plant = SoftArmPlant(joints=3)
    robot = plant.devices.robot

    def run(seed):
        plant.reset(seed)
        readings = []
        for _ in range(30):
            plant.command_pressures(np.tile([2.6e5, 1.8e5], 3))
            plant.step(0.02)
            readings.append(robot.read_state().q)
        return np.array(readings), plant.get_state()

    robot.activate()

    a, state_a = run(5)
    b, state_b = run(5)
    c, _ = run(6)
    np.testing.assert_array_equal(a, b)
    for key in state_a:
        np.testing.assert_array_equal(state_a[key], state_b[key])
    assert not np.array_equal(a, c)  # other seed, other encoder noise
    plant.close()


def test_symbolic_and_python_force_laws_agree():
    results = []
    for law in ("symbolic", "python"):
        plant = SoftArmPlant(joints=3, force_law=law)
        results.append(settle(plant, np.tile([3.0e5, 1.4e5], 3), 1.0))
        plant.close()
    np.testing.assert_allclose(results[0], results[1], atol=1e-10)


def test_symbolic_and_python_force_laws_agree_through_a_rate_limited_step():
    # a 0.23 MPa jump per tube is more than the valves follow without their rate limit
    results = []
    for law in ("symbolic", "python"):
        plant = SoftArmPlant(joints=1, force_law=law)
        results.append(settle(plant, [4.5e5, 0.0], 0.1))
        plant.close()
    np.testing.assert_allclose(results[0], results[1], atol=1e-10)


@pytest.mark.parametrize(("integrator", "step"), [("RK67", 5e-3), ("RK44", 1e-3)])
def test_the_integrators_match_a_fine_reference(integrator, step):
    runs = []
    for h, method in ((step, integrator), (1e-4, "RK67")):
        plant = SoftArmPlant(joints=3, integration_step=h, integrator=method)
        runs.append(settle(plant, np.tile([3.0e5, 1.4e5], 3), 1.0))
        plant.close()
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-6)  # rad


def test_diverging_configuration_raises_not_hangs():
    plant = SoftArmPlant(joints=5, integration_step=0.05, damping_ratio=5.0)
    plant.command_pressures(np.tile([4e5, 1e5], 5))
    with pytest.raises(SimulationDivergedError, match="diverged"):
        for _ in range(100):
            plant.step(0.05)
    plant.close()


def test_bad_parameters_name_the_key():
    with pytest.raises(ConfigError, match="joints: must be 1, 3 or 5"):
        SoftArmPlant(joints=2)
    with pytest.raises(ConfigError, match="payload"):
        SoftArmPlant(payload=5.0)
    with pytest.raises(ConfigError, match="active_joints"):
        SoftArmPlant(active_joints=(0,))
    with pytest.raises(ConfigError, match="integrator: must be one of"):
        SoftArmPlant(integrator="RK45")


def test_gripper_position_matches_a_product_of_rotation_matrices():
    def rotation(axis, angle):
        c, s = math.cos(angle), math.sin(angle)
        if axis == "z":
            return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    rng = np.random.default_rng(3)
    for q in rng.uniform(-1.6, 1.6, (50, 5)):
        frame, point = np.eye(3), np.zeros(3)
        for joint, angle in zip(JOINTS, q, strict=True):
            point = point + frame @ [0.0, 0.0, -joint.offset]
            frame = frame @ rotation(joint.axis, angle)
        expected = point + frame @ [0.0, 0.0, -GRIPPER_DEPTH]
        np.testing.assert_allclose(gripper_position(q), expected, atol=1e-12)


def test_gripper_position_at_rest_and_turned():
    depth = sum(j.offset for j in JOINTS) + GRIPPER_DEPTH
    np.testing.assert_allclose(gripper_position(np.zeros(5)), [0, 0, -depth], atol=1e-12)
    # j2 at +90° about y swings the hanging arm to -x (right-hand rule: z→x).
    turned = gripper_position(np.array([0, math.pi / 2, 0, 0, 0]))
    reach = depth - JOINTS[1].offset
    np.testing.assert_allclose(turned, [-reach, 0, -JOINTS[1].offset], atol=1e-12)
