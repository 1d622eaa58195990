import numpy as np
import pytest

from handeye_controllers.pid import PIDPressureController
from handeye_hal.errors import ConfigError
from handeye_hal.testing import FakeArmPlant, session_on
from handeye_hal.types import JointState, Observation, Reference


@pytest.fixture
def rig():
    plant = FakeArmPlant(joints=2, valves=True, supply=5e5)
    yield plant
    plant.close()


def closed_loop(plant, controller, reference, seconds, dt=0.02):
    """The controller following ``reference`` (a function of t) on the fake for ``seconds``;
    the joint angles at the end."""
    session = session_on(plant, lambda description: controller, reference, dt,
                         fields=("q", "dq"))
    for _ in range(round(seconds / dt)):
        session.step()
    return plant.devices.robot.read_state().q


def test_pid_reaches_a_step_with_constant_total_pressure(rig):
    controller = PIDPressureController(rig.devices.describe(0.02), kp=4e5, ki=4e5, kd=1e4,
                                       total_pressure=5e5)
    target = np.array([0.4, -0.3])
    q = closed_loop(rig, controller, lambda t: Reference(t=t, q=target, dq=np.zeros(2)), 8.0)
    np.testing.assert_allclose(q, target, atol=0.01)  # rad: the integral removes the offset
    p = controller.step(Observation(t=8.0, joints=JointState(8.0, q, np.zeros(2))),
                        Reference(t=8.0, q=target)).pressures
    np.testing.assert_allclose(p[0::2] + p[1::2], 5e5)
    assert np.all((p >= 0) & (p <= 5e5))


def test_anti_windup_bounds_the_integral_and_recovers(rig):
    controller = PIDPressureController(rig.devices.describe(0.02), kp=4e5, ki=4e5, kd=1e4,
                                       total_pressure=5e5, integral_limit=1e5)
    unreachable = np.array([1.45, 0.0])  # beyond what the pressures can reach on the fake
    wound = []

    def reference(t):
        if t >= 6.0 and not wound:
            wound.append(controller.diagnostics()["integral_max"])
        return Reference(t=t, q=unreachable if t < 6.0 else np.zeros(2), dq=np.zeros(2))

    q = closed_loop(rig, controller, reference, 12.0)
    assert wound[0] <= 1e5 + 1e-6
    np.testing.assert_allclose(q, 0.0, atol=0.02)


def test_integral_share_falls_with_joint_speed(rig):
    rig_description = rig.devices.describe(0.02)

    def integral_after(speed):
        controller = PIDPressureController(rig_description, kp=0.0, kd=0.0, ki=1e5,
                                           integral_velocity=0.2, derivative_filter=1e-3)
        for i in range(10):
            q = np.full(2, speed * i * 0.02)
            controller.step(Observation(t=i * 0.02, joints=JointState(i * 0.02, q,
                                                                      np.zeros(2))),
                            Reference(t=i * 0.02, q=q + 0.1))  # same error each tick
        return controller.diagnostics()["integral_max"]

    at_rest, moving = integral_after(0.0), integral_after(1.0)
    assert moving < 0.4 * at_rest


def test_needs_two_channels_per_joint():
    plant = FakeArmPlant(joints=2)  # no valves
    with pytest.raises(ConfigError, match=r"needs robot, valves|needs valves"):
        PIDPressureController(plant.devices.describe(0.02))
    plant.close()
    plant = FakeArmPlant(joints=2, valves=True)
    with pytest.raises(ConfigError, match="total_pressure"):
        PIDPressureController(plant.devices.describe(0.02), total_pressure=2e6)
    plant.close()
