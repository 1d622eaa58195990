"""Conformance check of a :class:`~handeye_hal.Plant`: devices, seeds, snapshots, truth."""

from __future__ import annotations

import json
from collections.abc import Callable
from functools import partial

import numpy as np

from handeye_hal.errors import ConfigError
from handeye_hal.plant import Plant
from handeye_hal.scene import CAPABILITIES
from handeye_hal.signals import check_values
from handeye_hal.testing.conformance.devices import DEVICE_CHECKS
from handeye_hal.testing.conformance.report import Report, require
from handeye_hal.types import CommandMode, JointCommand

__all__ = ["check_plant", "drive"]


def drive(plant: Plant, steps: int, dt: float) -> list[np.ndarray]:
    """Drive ``plant`` with fixed set-points for ``steps`` steps; return what its devices
    sensed at each step (joint positions, pressures and frames, flattened)."""
    devices = plant.devices
    sensed = []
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
        obs = devices.observe(plant.time)
        parts = [obs.joints.q if obs.joints else np.zeros(0),
                 obs.pressures.p if obs.pressures else np.zeros(0),
                 obs.frame.image.ravel().astype(float) if obs.frame else np.zeros(0)]
        sensed.append(np.concatenate(parts))
    return sensed


def _command_elsewhere(plant: Plant) -> None:
    """Commands unlike :func:`drive`'s: other pressures, another pose, the gripper
    switched."""
    devices = plant.devices
    if devices.valves is not None:
        low, high = devices.valves.pressure_range
        devices.valves.set_pressures(np.full(devices.valves.n_channels, low + 0.1 * (high - low)))
    robot = devices.robot
    if robot is not None and CommandMode.POSITION in robot.command_modes:
        limits = robot.joint_limits
        robot.command(JointCommand(CommandMode.POSITION, 0.8 * limits.lower
                                   + 0.2 * limits.upper))
    if devices.gripper is not None:
        devices.gripper.set_active(not devices.gripper.active)


def _snapshot(plant: Plant) -> dict[str, np.ndarray]:
    return {k: np.array(v, dtype=float) for k, v in plant.get_state().items()}


def _same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def _same_readings(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y, equal_nan=True)
                                    for x, y in zip(a, b, strict=True))


def _check_scene(report: Report, plant: Plant) -> None:
    """Every declared scene capability is a known one whose methods the plant has; the
    view capabilities answer in their shapes and render without advancing time."""
    unknown = sorted(set(plant.scene) - set(CAPABILITIES))
    with report.check("declares only known scene capabilities"):
        require(not unknown, f"unknown scene capabilities {unknown}; known: "
                f"{', '.join(CAPABILITIES)}")
    for name in sorted(set(plant.scene) & set(CAPABILITIES)):
        with report.check(f"scene capability {name!r} is implemented"):
            require(isinstance(plant, CAPABILITIES[name]), f"declares {name!r} but lacks "
                    f"a method of {CAPABILITIES[name].__name__}")
            before = plant.time
            if name == "render_view":
                frame = plant.render_view()  # type: ignore[attr-defined]
                require(frame.image.ndim in (2, 3), "render_view gave no image")
            if name == "project_view":
                point = np.asarray(plant.view_point((0.0, 0.0)))  # type: ignore[attr-defined]
                require(point.shape == (2,), f"view_point gave shape {point.shape}")
                back = np.asarray(plant.image_position(point[None, :]))  # type: ignore[attr-defined]
                require(back.shape == (1, 2), f"image_position gave shape {back.shape}")
                if np.all(np.isfinite(point)):
                    require(bool(np.allclose(back, 0.0, atol=1e-6)), "image_position does not "
                            f"invert view_point: the centre's point appears at {back[0]}")
            require(plant.time == before, f"{name} advanced the plant's time")


def check_plant(make: Callable[[], Plant], *, dt: float = 0.02, steps: int = 25) -> Report:
    """Check a :class:`Plant` built by ``make()``.

    Devices conform; the same seed and inputs give identical states and readings and
    another seed different readings (or identical ones for a plant that is not
    ``stochastic``); snapshots restore exactly; ``truth()`` gives its declared signals;
    ``poses()`` are rigid transforms; every ``adjustable`` quantity takes the ends of its
    range and refuses a value outside it; every declared scene capability is implemented
    (:mod:`handeye_hal.scene`); closing closes every device.
    """
    plant = make()
    report = Report(f"plant {type(plant).__name__}")
    try:
        devices = plant.devices.present()
        with report.check("offers at least one device"):
            require(bool(devices), "no devices")
        for device in devices.values():
            device.activate()
        with report.check("same seed and inputs give identical states and readings"):
            plant.reset(seed=7)
            first_readings = drive(plant, steps, dt)
            first = _snapshot(plant)
            plant.reset(seed=7)
            again = drive(plant, steps, dt)
            require(_same(first, _snapshot(plant)), "states differ between identical runs")
            require(_same_readings(first_readings, again), "readings differ between "
                    "identical runs")
        with report.check("another seed gives other readings (if stochastic)"):
            plant.reset(seed=8)
            other = drive(plant, steps, dt)
            same = _same_readings(first_readings, other)
            if plant.stochastic:
                require(not same, "seeds 7 and 8 gave identical readings; the seed does not "
                        "reach the plant's noise (or declare `stochastic` False)")
            else:
                require(same, "not stochastic, yet seeds 7 and 8 gave different readings")
        with report.check("time advances by dt per step"):
            plant.reset(seed=1)
            plant.step(dt)
            require(abs(plant.time - dt) < 1e-9, f"time {plant.time} after one step of {dt}")
        with report.check("set_state restores a snapshot exactly"):
            plant.reset(seed=3)
            drive(plant, 5, dt)
            snapshot = plant.get_state()
            drive(plant, steps, dt)
            after = _snapshot(plant)
            plant.set_state(snapshot)
            drive(plant, steps, dt)
            require(_same(after, _snapshot(plant)), "replay from a snapshot differs")
        with report.check("truth() gives its declared signals, finite"):
            values = check_values(f"plant {type(plant).__name__}", plant.signals(),
                                  plant.truth())
            for key, value in values.items():
                require(bool(np.all(np.isfinite(value))), f"truth {key!r} not finite")
        if plant.truth_waits_for_step:
            with report.check("commands change truth() only when the plant steps"):
                before = {k: np.array(v, dtype=float) for k, v in plant.truth().items()}
                _command_elsewhere(plant)
                after = {k: np.array(v, dtype=float) for k, v in plant.truth().items()}
                changed = [k for k in before if not np.array_equal(before[k], after[k],
                                                                    equal_nan=True)]
                require(not changed, f"says truth_waits_for_step, but a command changed "
                        f"{', '.join(changed)} at once")
        with report.check("report() is plain data for the manifest (JSON)"):
            said = plant.report()
            require(isinstance(said, dict), f"report() gave a {type(said).__name__}")
            json.dumps(said, allow_nan=False)
        with report.check("poses() are rigid transforms (4, 4)"):
            for name, pose in plant.poses().items():
                pose = np.asarray(pose, dtype=float)
                require(pose.shape == (4, 4), f"pose {name!r} has shape {pose.shape}")
                rotation = pose[:3, :3]
                require(bool(np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6))
                        and bool(np.allclose(pose[3], [0, 0, 0, 1])),
                        f"pose {name!r} is not a rigid transform: {pose.tolist()}")
        for name, quantity in plant.adjustable.items():
            with report.check(f"adjust({name!r}) takes its range [{quantity.low:g}, "
                              f"{quantity.high:g}] {quantity.unit}"):
                for end in (quantity.low, quantity.high):
                    plant.adjust(name, end)
                    plant.step(dt)
            beyond = quantity.high + 1.0 + abs(quantity.high)
            report.expect_raises(f"adjust({name!r}) refuses a value outside its range",
                                 ConfigError, partial(plant.adjust, name, beyond))
        report.expect_raises("adjusting an unknown quantity is refused", ConfigError,
                             lambda: plant.adjust("no such quantity", 0.0))
        _check_scene(report, plant)
        for role, device in devices.items():
            report.extend(DEVICE_CHECKS[role](device, close=False))
    finally:
        with report.check("close is idempotent and closes every device"):
            plant.close()
            plant.close()
            for role, device in plant.devices.present().items():
                require(device.closed, f"{role} left open")
    return report
