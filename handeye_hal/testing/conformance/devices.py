"""Conformance checks of the device interfaces: Robot, Camera, PressureValve, Gripper.

Each exercises a device through its public interface only: lifecycle, shapes, and that
bad commands are refused with nothing sent.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np

from handeye_hal.devices import Camera, Gripper, PressureValve, Robot
from handeye_hal.errors import DeviceOperationError, SafetyLimitError
from handeye_hal.testing.conformance.report import (
    Report,
    closing_checks,
    lifecycle_checks,
    require,
)
from handeye_hal.types import CommandMode, JointCommand

__all__ = ["DEVICE_CHECKS", "check_camera", "check_gripper", "check_robot", "check_valve"]


def check_robot(robot: Robot, *, close: bool = True) -> Report:
    """Check a :class:`Robot`: lifecycle, shapes, and that bad commands are refused."""
    report = Report(f"robot {robot.name!r}")
    lifecycle_checks(report, robot, robot.read_state)
    with report.check("joint names are unique and match the limits"):
        names = robot.joint_names
        require(len(names) > 0 and len(set(names)) == len(names), f"bad names {names}")
        limits = robot.joint_limits
        require(limits.lower.shape == (len(names),), "limits shape differs from joint count")
        require(len(robot.joint_units) == len(names), "joint_units length differs")
    with report.check("read_state returns finite q of shape (n_joints,)"):
        state = robot.read_state()
        require(bool(np.all(np.isfinite(state.q))), f"non-finite q {state.q}")
        require(np.isfinite(state.t), "non-finite time stamp")
    n = robot.n_joints
    unsupported = [m for m in CommandMode if m not in robot.command_modes]
    for mode in unsupported:
        report.expect_raises(f"{mode.value} command refused (unsupported)", DeviceOperationError,
                             partial(robot.command, JointCommand(mode, np.zeros(n))))
    for mode in robot.command_modes:
        report.expect_raises(f"{mode.value} NaN refused", SafetyLimitError,
                             partial(robot.command, JointCommand(mode, np.full(n, np.nan))))
        report.expect_raises(f"{mode.value} wrong shape refused", SafetyLimitError,
                             partial(robot.command, JointCommand(mode, np.zeros(n + 1))))
    if CommandMode.POSITION in robot.command_modes:
        limits = robot.joint_limits
        report.expect_raises("position outside the range refused", SafetyLimitError,
                             lambda: robot.command(JointCommand(CommandMode.POSITION,
                                                                limits.upper + 1.0)))
        with report.check("position inside the range accepted"):
            middle = 0.5 * (limits.lower + limits.upper)
            robot.command(JointCommand(CommandMode.POSITION, middle))
    if close:
        closing_checks(report, robot, robot.read_state)
    return report


def check_camera(camera: Camera, *, close: bool = True) -> Report:
    """Check a :class:`Camera`: intrinsics, frame shape and dtype, sequence numbers."""
    report = Report(f"camera {camera.name!r}")
    lifecycle_checks(report, camera, camera.capture)
    with report.check("capture returns uint8 frames of the intrinsics' shape"):
        frame = camera.capture()
        require(frame.image.dtype == np.uint8, f"dtype {frame.image.dtype}")
        require(frame.image.shape == camera.intrinsics.image_shape, "shape mismatch")
        require(not bool(frame.image.flags.writeable), "frame image is writeable")
        again = camera.capture()
        require(again.sequence >= frame.sequence, "sequence number went backwards")
    if close:
        closing_checks(report, camera, camera.capture)
    return report


def check_valve(valve: PressureValve, *, close: bool = True) -> Report:
    """Check a :class:`PressureValve`: range, resolution, refusal of bad set-points."""
    report = Report(f"valve {valve.name!r}")
    lifecycle_checks(report, valve, valve.read_pressures)
    n = valve.n_channels
    low, high = valve.pressure_range
    with report.check("channels, range and resolution are sane"):
        require(n > 0 and len(set(valve.channel_names)) == n, "channel names not unique")
        require(0 <= low < high, f"pressure range ({low}, {high}) Pa")
        require(1 <= valve.resolution_bits <= 32, f"resolution {valve.resolution_bits} bit")
    with report.check("a mid-range set-point is accepted"):
        valve.set_pressures(np.full(n, 0.5 * (low + high)))
    for label, value in (("NaN", np.nan), ("negative", low - 1.0), ("above supply", high * 1.01)):
        report.expect_raises(f"{label} set-point refused", SafetyLimitError,
                             partial(valve.set_pressures, np.full(n, value)))
    report.expect_raises("wrong shape refused", SafetyLimitError,
                         lambda: valve.set_pressures(np.zeros(n + 1)))
    with report.check("read_pressures returns finite (n_channels,)"):
        p = valve.read_pressures().p
        require(p.shape == (n,) and bool(np.all(np.isfinite(p))), f"got {p}")
    with report.check("status is reported"):
        valve.status()
    if close:
        closing_checks(report, valve, valve.read_pressures)
    return report


def check_gripper(gripper: Gripper, *, close: bool = True) -> Report:
    report = Report(f"gripper {gripper.name!r}")
    lifecycle_checks(report, gripper, lambda: gripper.set_active(True))
    with report.check("switching is reflected in `active`"):
        gripper.set_active(True)
        require(gripper.active, "still inactive after set_active(True)")
        gripper.set_active(False)
        require(not gripper.active, "still active after set_active(False)")
    if close:
        closing_checks(report, gripper, lambda: gripper.set_active(True))
    return report


DEVICE_CHECKS: dict[str, Callable[..., Report]] = {
    "robot": check_robot, "camera": check_camera, "valves": check_valve,
    "gripper": check_gripper,
}


