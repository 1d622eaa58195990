import numpy as np
import pytest

from handeye_hal.errors import DeviceOperationError, DeviceStateError, SafetyLimitError
from handeye_hal.testing import FakeArmPlant
from handeye_hal.types import CommandMode, JointCommand, JointLimits, JointState


def test_data_is_frozen_and_read_only():
    q = np.array([0.1, 0.2])
    state = JointState(t=0.0, q=q, dq=np.zeros(2))
    q[0] = 5.0  # the caller's array is copied
    assert state.q[0] == 0.1
    with pytest.raises(ValueError):
        state.q[0] = 1.0
    with pytest.raises(AttributeError):
        state.t = 1.0  # type: ignore[misc]


def test_shape_mismatch_is_rejected():
    with pytest.raises(ValueError, match="expected shape"):
        JointState(t=0.0, q=np.zeros(2), dq=np.zeros(3))
    with pytest.raises(ValueError, match="upper"):
        JointLimits(np.ones(2), np.zeros(2), np.ones(2))


def test_lifecycle_and_validation_of_commands():
    plant = FakeArmPlant(joints=2)
    robot = plant.devices.robot
    with pytest.raises(DeviceStateError, match="activate"):
        robot.read_state()
    with robot:
        assert robot.read_state().q.shape == (2,)
        with pytest.raises(SafetyLimitError, match="outside"):
            robot.command(JointCommand(CommandMode.POSITION, np.array([0.0, 9.0])))
        with pytest.raises(SafetyLimitError, match="expected finite"):
            robot.command(JointCommand(CommandMode.VELOCITY, np.array([np.nan, 0.0])))
        robot.command(JointCommand(CommandMode.POSITION, np.array([0.5, -0.5])))
        plant.step(2.0)
        np.testing.assert_allclose(robot.read_state().q, [0.5, -0.5], atol=1e-3)
    robot.close()  # idempotent
    with pytest.raises(DeviceStateError, match="closed"):
        robot.activate()
    plant.close()


def test_read_only_robot_refuses_commands_and_valves_check_range():
    plant = FakeArmPlant(joints=1, valves=True, supply=4e5)
    robot, valves = plant.devices.robot, plant.devices.valves
    with robot, valves:
        with pytest.raises(DeviceOperationError, match="does not accept position"):
            robot.command(JointCommand(CommandMode.POSITION, np.zeros(1)))
        with pytest.raises(SafetyLimitError, match=r"outside \[0, 400000\] Pa for channel"):
            valves.set_pressures([5e5, 0.0])
        with pytest.raises(SafetyLimitError, match="expected shape"):
            valves.set_pressures([1e5])
        valves.set_pressures([3e5, 1e5])
        for _ in range(100):
            plant.step(0.02)
        assert robot.read_state().q[0] > 0.5  # more agonist pressure moves the joint positively
    plant.close()


def test_unclosed_device_warns():
    plant = FakeArmPlant(joints=1)
    robot = plant.devices.robot
    robot.activate()
    with pytest.warns(ResourceWarning, match="not closed"):
        robot.__del__()
    plant.close()


def test_a_controller_stepped_before_reset_says_so_also_under_python_O():
    """Runtime checks are errors, not asserts (which python -O drops)."""
    import subprocess
    import sys

    code = ("from handeye_hal.gym.policy import PolicyController\n"
            "from handeye_hal.testing import FakeArmPlant\n"
            "from handeye_hal.types import Observation, Reference\n"
            "from handeye_hal.errors import UsageError\n"
            "plant = FakeArmPlant(joints=1, valves=True)\n"
            "controller = PolicyController(plant.devices.describe(0.02),"
            " policy='handeye_hal.gym.policies:HoldPolicy')\n"
            "try:\n"
            "    controller.step(Observation(t=0.0), Reference(t=0.0))\n"
            "except UsageError as exc:\n"
            "    print(exc)\n")
    result = subprocess.run([sys.executable, "-O", "-c", code], capture_output=True,
                            text=True, check=True)
    assert "call reset() before step()" in result.stdout, result.stdout + result.stderr
