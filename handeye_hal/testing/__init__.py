"""Fakes and conformance checkers for plug-in authors and the test suite."""

from handeye_hal.testing.conformance import (
    ConformanceError,
    Report,
    check_camera,
    check_controller,
    check_driver,
    check_gripper,
    check_perceiver,
    check_plant,
    check_plugin,
    check_robot,
    check_task,
    check_valve,
)
from handeye_hal.testing.fake_controllers import IdleController, ProportionalJointController
from handeye_hal.testing.fakes import (
    FakeArmPlant,
    FakeCamera,
    FakeGripper,
    FakeRobot,
    FakeValve,
)
from handeye_hal.testing.sessions import ReferenceTask, session_on

__all__ = [
    "ConformanceError", "FakeArmPlant", "FakeCamera", "FakeGripper", "FakeRobot", "FakeValve",
    "IdleController", "ProportionalJointController", "Report", "check_camera", "check_controller",
    "check_driver", "check_gripper", "check_perceiver", "check_plant", "check_plugin",
    "check_robot",
    "check_task", "check_valve", "ReferenceTask", "session_on",
]
