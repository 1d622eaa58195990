"""handeye-hal: a hardware-abstraction layer for visually guided robot control.

The core defines the interfaces (:class:`Robot`, :class:`Camera`, :class:`PressureValve`,
:class:`Plant`, :class:`Controller`, :class:`Task`), the data that crosses them, the plug-in
registry, scenarios, the loop runner and run records. Plants, drivers and controllers are
plug-ins registered through entry points.
"""

from handeye_hal.controller import Controller, LearnedState
from handeye_hal.devices import Camera, Gripper, PressureValve, Robot
from handeye_hal.driver import Driver
from handeye_hal.plant import DeviceSet, Plant, Steppable
from handeye_hal.task import Task
from handeye_hal.types import (
    CameraIntrinsics,
    Command,
    CommandMode,
    Frame,
    JointCommand,
    JointLimits,
    JointState,
    Observation,
    PressureState,
    Reference,
    RigDescription,
    ValveState,
    ValveStatus,
)

__version__ = "0.1.0"

__all__ = [
    "Camera", "CameraIntrinsics", "Command", "CommandMode", "Controller", "DeviceSet",
    "Driver", "Frame", "Gripper", "JointCommand", "JointLimits", "JointState", "LearnedState",
    "Observation", "Plant", "PressureState", "PressureValve", "Reference", "RigDescription",
    "Robot", "Steppable", "Task", "ValveState", "ValveStatus", "__version__",
]
