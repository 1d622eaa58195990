"""Conformance checkers for every interface, in the spirit of Gymnasium's ``check_env``.

Each ``check_*`` function exercises one plug-in through its public interface only and
returns a :class:`Report`; ``report.raise_for_problems()`` turns failures into a
:class:`ConformanceError`. :func:`check_plugin` builds a registered plug-in with its default
parameters and runs the matching checker (what ``handeye check NAME`` does).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np

from handeye_hal.controller import Controller
from handeye_hal.devices import Camera, Gripper, PressureValve, Robot
from handeye_hal.driver import Driver
from handeye_hal.errors import (
    ConfigError,
    DeviceOperationError,
    DeviceStateError,
    HandeyeError,
    SafetyLimitError,
)
from handeye_hal.params import bind_parameters
from handeye_hal.plant import Plant
from handeye_hal.registry import Registry, default_registry
from handeye_hal.task import Task
from handeye_hal.testing.fakes import FakeArmPlant
from handeye_hal.types import (
    Command,
    CommandMode,
    JointCommand,
    Reference,
    RigDescription,
)

__all__ = [
    "ConformanceError", "Report", "check_camera", "check_controller", "check_driver",
    "check_gripper", "check_plant", "check_plugin", "check_robot", "check_task", "check_valve",
]


class ConformanceError(HandeyeError, AssertionError):
    """A plug-in does not honour its interface; the message lists every failed check."""


@dataclass
class Report:
    """Outcome of a conformance check: each check's name and its problem (None if passed)."""

    subject: str
    results: list[tuple[str, str | None]] = field(default_factory=list)

    @property
    def problems(self) -> list[str]:
        return [f"{name}: {problem}" for name, problem in self.results if problem]

    @property
    def ok(self) -> bool:
        return not self.problems

    def extend(self, other: Report) -> None:
        self.results.extend((f"{other.subject}: {n}", p) for n, p in other.results)

    @contextlib.contextmanager
    def check(self, name: str) -> Iterator[None]:
        """Record the block as one check; any exception is its problem."""
        try:
            yield
        except Exception as exc:
            self.results.append((name, f"{type(exc).__name__}: {exc}"))
        else:
            self.results.append((name, None))

    def expect_raises(self, name: str, error: type[BaseException], action: Callable[[], Any]
                      ) -> None:
        try:
            action()
        except error:
            self.results.append((name, None))
        except Exception as exc:
            self.results.append((name, f"raised {type(exc).__name__} ({exc}), expected "
                                       f"{error.__name__}"))
        else:
            self.results.append((name, f"did not raise {error.__name__}"))

    def raise_for_problems(self) -> None:
        if self.problems:
            raise ConformanceError(f"{self.subject} fails {len(self.problems)} check(s):\n  "
                                   + "\n  ".join(self.problems))


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConformanceError(message)


def _lifecycle_checks(report: Report, device: Any, use: Callable[[], Any]) -> None:
    """Checks common to all devices; leaves the device active."""
    if device.lifecycle_state.value != "active":
        report.expect_raises("use before activate raises DeviceStateError", DeviceStateError, use)
    with report.check("activate twice is harmless"):
        device.activate()
        device.activate()


def _closing_checks(report: Report, device: Any, use: Callable[[], Any]) -> None:
    with report.check("close is idempotent"):
        device.close()
        device.close()
    report.expect_raises("use after close raises DeviceStateError", DeviceStateError, use)


def check_robot(robot: Robot, *, close: bool = True) -> Report:
    """Check a :class:`Robot`: lifecycle, shapes, and that bad commands are refused."""
    report = Report(f"robot {robot.name!r}")
    _lifecycle_checks(report, robot, robot.read_state)
    with report.check("joint names are unique and match the limits"):
        names = robot.joint_names
        _require(len(names) > 0 and len(set(names)) == len(names), f"bad names {names}")
        limits = robot.joint_limits
        _require(limits.lower.shape == (len(names),), "limits shape differs from joint count")
        _require(len(robot.joint_units) == len(names), "joint_units length differs")
    with report.check("read_state returns finite q of shape (n_joints,)"):
        state = robot.read_state()
        _require(bool(np.all(np.isfinite(state.q))), f"non-finite q {state.q}")
        _require(np.isfinite(state.t), "non-finite time stamp")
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
        _closing_checks(report, robot, robot.read_state)
    return report


def check_camera(camera: Camera, *, close: bool = True) -> Report:
    """Check a :class:`Camera`: intrinsics, frame shape and dtype, sequence numbers."""
    report = Report(f"camera {camera.name!r}")
    _lifecycle_checks(report, camera, camera.capture)
    with report.check("capture returns uint8 frames of the intrinsics' shape"):
        frame = camera.capture()
        _require(frame.image.dtype == np.uint8, f"dtype {frame.image.dtype}")
        _require(frame.image.shape == camera.intrinsics.image_shape, "shape mismatch")
        _require(not bool(frame.image.flags.writeable), "frame image is writeable")
        again = camera.capture()
        _require(again.sequence >= frame.sequence, "sequence number went backwards")
    if close:
        _closing_checks(report, camera, camera.capture)
    return report


def check_valve(valve: PressureValve, *, close: bool = True) -> Report:
    """Check a :class:`PressureValve`: range, resolution, refusal of bad set-points."""
    report = Report(f"valve {valve.name!r}")
    _lifecycle_checks(report, valve, valve.read_pressures)
    n = valve.n_channels
    low, high = valve.pressure_range
    with report.check("channels, range and resolution are sane"):
        _require(n > 0 and len(set(valve.channel_names)) == n, "channel names not unique")
        _require(0 <= low < high, f"pressure range ({low}, {high}) Pa")
        _require(1 <= valve.resolution_bits <= 32, f"resolution {valve.resolution_bits} bit")
    with report.check("a mid-range set-point is accepted"):
        valve.set_pressures(np.full(n, 0.5 * (low + high)))
    for label, value in (("NaN", np.nan), ("negative", low - 1.0), ("above supply", high * 1.01)):
        report.expect_raises(f"{label} set-point refused", SafetyLimitError,
                             partial(valve.set_pressures, np.full(n, value)))
    report.expect_raises("wrong shape refused", SafetyLimitError,
                         lambda: valve.set_pressures(np.zeros(n + 1)))
    with report.check("read_pressures returns finite (n_channels,)"):
        p = valve.read_pressures().p
        _require(p.shape == (n,) and bool(np.all(np.isfinite(p))), f"got {p}")
    with report.check("status is reported"):
        valve.status()
    if close:
        _closing_checks(report, valve, valve.read_pressures)
    return report


def check_gripper(gripper: Gripper, *, close: bool = True) -> Report:
    report = Report(f"gripper {gripper.name!r}")
    _lifecycle_checks(report, gripper, lambda: gripper.set_active(True))
    with report.check("switching is reflected in `active`"):
        gripper.set_active(True)
        _require(gripper.active, "still inactive after set_active(True)")
        gripper.set_active(False)
        _require(not gripper.active, "still active after set_active(False)")
    if close:
        _closing_checks(report, gripper, lambda: gripper.set_active(True))
    return report


_DEVICE_CHECKS: dict[str, Callable[..., Report]] = {
    "robot": check_robot, "camera": check_camera, "valves": check_valve,
    "gripper": check_gripper,
}


def _drive(plant: Plant, steps: int, dt: float) -> None:
    devices = plant.devices
    for _ in range(steps):
        if devices.valves is not None:
            low, high = devices.valves.pressure_range
            p = np.full(devices.valves.n_channels, 0.5 * (low + high))
            p[::2] = 0.6 * high
            devices.valves.set_pressures(p)
        robot = devices.robot
        if robot is not None and CommandMode.POSITION in robot.command_modes:
            limits = robot.joint_limits
            robot.command(JointCommand(CommandMode.POSITION, 0.4 * limits.lower
                                       + 0.6 * limits.upper))
        plant.step(dt)


def _snapshot(plant: Plant) -> dict[str, np.ndarray]:
    return {k: np.array(v, dtype=float) for k, v in plant.get_state().items()}


def _same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def check_plant(make: Callable[[], Plant], *, dt: float = 0.02, steps: int = 25) -> Report:
    """Check a :class:`Plant` built by ``make()``: devices, determinism, snapshots, closing."""
    plant = make()
    report = Report(f"plant {type(plant).__name__}")
    try:
        devices = plant.devices.present()
        with report.check("offers at least one device"):
            _require(bool(devices), "no devices")
        for device in devices.values():
            device.activate()
        with report.check("same seed and inputs give identical states"):
            plant.reset(seed=7)
            _drive(plant, steps, dt)
            first = _snapshot(plant)
            plant.reset(seed=7)
            _drive(plant, steps, dt)
            _require(_same(first, _snapshot(plant)), "states differ between identical runs")
        with report.check("time advances by dt per step"):
            plant.reset(seed=1)
            plant.step(dt)
            _require(abs(plant.time - dt) < 1e-9, f"time {plant.time} after one step of {dt}")
        with report.check("set_state restores a snapshot exactly"):
            plant.reset(seed=3)
            _drive(plant, 5, dt)
            snapshot = plant.get_state()
            _drive(plant, steps, dt)
            after = _snapshot(plant)
            plant.set_state(snapshot)
            _drive(plant, steps, dt)
            _require(_same(after, _snapshot(plant)), "replay from a snapshot differs")
        with report.check("truth() returns finite arrays"):
            for key, value in plant.truth().items():
                _require(bool(np.all(np.isfinite(value))), f"truth {key!r} not finite")
        for role, device in devices.items():
            report.extend(_DEVICE_CHECKS[role](device, close=False))
    finally:
        with report.check("close is idempotent and closes every device"):
            plant.close()
            plant.close()
            for role, device in plant.devices.present().items():
                _require(device.closed, f"{role} left open")
    return report


def rig_for(requires: frozenset[str], joints: int = 3) -> FakeArmPlant:
    """A fake plant offering the roles in ``requires``.

    Pressure-driven controllers get valves (two channels per joint, read-only encoders);
    others get a position/velocity-commanded arm. A plug-in that needs another joint
    count says so with a class attribute ``conformance_joints``.
    """
    return FakeArmPlant(joints=joints, valves="valves" in requires,
                        camera="camera" in requires, gripper="gripper" in requires)


def check_controller(factory: Callable[..., Controller], params: dict[str, Any] | None = None,
                     *, ticks: int = 60, period: float = 0.02) -> Report:
    """Check a :class:`Controller` class in a closed loop with a fake plant.

    Commands must be :class:`Command` objects whose values the fake devices accept (right
    shape, finite, in range); a rig lacking a required role must be refused.
    """
    params = params or {}
    requires: frozenset[str] = getattr(factory, "requires", frozenset())
    report = Report(f"controller {getattr(factory, '__name__', factory)!s}")
    if requires:
        bare = RigDescription(control_period=period)
        report.expect_raises("a rig without the required devices is refused", ConfigError,
                             lambda: factory(bare, **params))
    plant = rig_for(requires, getattr(factory, "conformance_joints", 3))
    devices = plant.devices
    controller = None
    try:
        for device in devices.present().values():
            device.activate()
        rig = devices.describe(period)
        with report.check("builds from a RigDescription and resets"):
            controller = factory(rig, **params)
            controller.reset(np.random.default_rng(0))
        if controller is None:
            return report
        with report.check(f"{ticks} closed-loop ticks give valid commands"):
            for i in range(ticks):
                t = i * period
                obs = devices.observe(t)
                q = 0.3 * np.sin(t) * np.ones(rig.n_joints)
                command = controller.step(obs, Reference(t=t, q=q, dq=0.3 * np.cos(t)
                                                         * np.ones(rig.n_joints),
                                                         ddq=-q))
                _require(isinstance(command, Command), f"step returned {type(command)}")
                if command.joints is not None and devices.robot is not None:
                    devices.robot.command(command.joints)
                if command.pressures is not None:
                    _require(devices.valves is not None, "pressures sent to a rig without valves")
                    devices.valves.set_pressures(command.pressures)  # type: ignore[union-attr]
                if command.gripper_active is not None and devices.gripper is not None:
                    devices.gripper.set_active(command.gripper_active)
                plant.step(period)
        with report.check("diagnostics keep the same keys"):
            keys = set(controller.diagnostics())
            controller.step(devices.observe(ticks * period),
                            Reference(t=ticks * period, q=np.zeros(rig.n_joints)))
            _require(set(controller.diagnostics()) == keys, "diagnostic keys changed")
    finally:
        with report.check("close is idempotent"):
            if controller is not None:
                controller.close()
                controller.close()
        plant.close()
    return report


def check_task(factory: Callable[..., Task], params: dict[str, Any] | None = None) -> Report:
    """Check a :class:`Task` on a fake 3-joint rig with the roles it requires (or on the
    registered plant it names in ``Task.plant``): references are finite and well shaped."""
    report = Report(f"task {getattr(factory, '__name__', factory)!s}")
    plant_name = getattr(factory, "plant", None)
    if isinstance(plant_name, str):  # a task of one scene: check it on that plant
        plant_factory = default_registry.load("plants", plant_name)
        values = dict(getattr(factory, "plant_parameters", {}))
        plant = plant_factory(**bind_parameters(plant_factory, values, path=plant_name))
    else:
        plant = rig_for(getattr(factory, "requires", frozenset()))
    try:
        rig = plant.devices.describe(0.02)
        task = factory(**(params or {}))
        with report.check("resets on a rig"):
            task.reset(rig, np.random.default_rng(0), plant)
        with report.check("references are finite and have one entry per joint"):
            for t in np.linspace(0.0, 10.0, 21):
                ref = task.reference(float(t))
                _require(isinstance(ref, Reference), f"reference() returned {type(ref)}")
                for name in ("q", "dq", "ddq"):
                    value = getattr(ref, name)
                    if value is not None:
                        _require(value.shape == (rig.n_joints,), f"{name} shape {value.shape}")
                        _require(bool(np.all(np.isfinite(value))), f"{name} not finite")
    finally:
        plant.close()
    return report


def check_driver(driver: Driver) -> Report:
    """Check the devices a :class:`Driver` provides, then close it."""
    report = Report(f"driver {type(driver).__name__}")
    try:
        devices = driver.devices.present()
        with report.check("provides at least one device"):
            _require(bool(devices), "no devices")
        for role, device in devices.items():
            report.extend(_DEVICE_CHECKS[role](device, close=False))
    finally:
        with report.check("close is idempotent"):
            driver.close()
            driver.close()
    return report


def check_plugin(kind: str, name: str, registry: Registry | None = None) -> Report:
    """Build the registered plug-in ``name`` of ``kind`` with default parameters and check it."""
    registry = registry or default_registry
    factory = registry.load(kind, name)
    params = bind_parameters(factory, {}, path=name)
    if kind == "plants":
        return check_plant(lambda: factory(**params))
    if kind == "controllers":
        return check_controller(factory, params)
    if kind == "tasks":
        return check_task(factory, params)
    if kind == "drivers":
        return check_driver(factory(**params))
    raise ConfigError(f"no conformance checker for {kind!r}")

