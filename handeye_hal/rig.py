"""Build a rig from a scenario: plant, drivers, devices, perception, controller and task.

Seeds: one :class:`numpy.random.SeedSequence` from ``scenario.seed`` is split into
independent streams for the plant, the controller, the task and the perception stage
(in that order, so a stream never changes when another is added), and every random
choice of a run, the learners' initial weights included, comes from them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from handeye_hal.controller import Controller
from handeye_hal.driver import Driver
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perceiver, Perception
from handeye_hal.plant import DeviceSet, Plant
from handeye_hal.registry import Registry, default_registry
from handeye_hal.scenario import PluginConfig, Scenario
from handeye_hal.task import Task
from handeye_hal.types import RigDescription

__all__ = ["Rig", "build", "plant_seed", "reset", "seed_streams"]

log = logging.getLogger(__name__)

_STREAMS = ("plant", "controller", "task", "perception")


def seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """The independent seed streams of a run with scenario seed ``seed``, by role."""
    return dict(zip(_STREAMS, np.random.SeedSequence(seed).spawn(len(_STREAMS)),
                    strict=True))


def plant_seed(seed: int) -> int:
    """The seed :func:`build` gives the plant for a scenario seed (for plants run elsewhere,
    such as behind a CAN bus, that must reproduce an in-process run)."""
    return int(seed_streams(seed)["plant"].generate_state(1)[0])


def construct(config: PluginConfig, section: str, registry: Registry, *args: Any) -> Any:
    """Build the plug-in of ``config``; its errors name the scenario section."""
    factory = registry.load(config.kind, config.name)
    try:
        return factory(*args, **config.params)
    except ConfigError as exc:
        raise exc.at(section) from exc
    except (ValueError, TypeError) as exc:
        raise ConfigError(str(exc), path=section) from exc


@dataclass
class Rig:
    """Everything a run is built from; see :func:`build`."""

    plant: Plant | None
    drivers: list[Driver]
    devices: DeviceSet
    perception: Perception
    description: RigDescription
    controller: Controller
    task: Task

    def close(self) -> None:
        errors = []
        for closer in (self.controller.close, *(d.close for d in self.drivers),
                       *(dev.close for dev in self.devices.present().values()),
                       *([self.plant.close] if self.plant else [])):
            try:
                closer()
            except Exception as exc:  # close everything even if one part fails
                errors.append(exc)
        if errors:
            log.warning("errors while closing the rig: %s", "; ".join(map(str, errors)))


def build(scenario: Scenario, *, registry: Registry | None = None,
          run_directory: Any = None) -> Rig:
    """Build and activate plant, drivers, devices, perception, controller and task."""
    registry = registry or default_registry
    streams = seed_streams(scenario.seed)
    plant: Plant | None = None
    drivers: list[Driver] = []
    devices = DeviceSet()
    opened: list[Any] = []
    try:
        if scenario.plant is not None:
            plant = construct(scenario.plant, "plant", registry)
            opened.append(plant)
            plant.reset(plant_seed(scenario.seed))
            devices = plant.devices
        for i, config in enumerate(scenario.drivers):
            driver = construct(config, f"drivers[{i}]", registry)
            opened.append(driver)
            if run_directory is not None:
                driver.attach_run_directory(run_directory)
            drivers.append(driver)
            devices = devices.overridden_by(driver.devices)
        for device in devices.present().values():
            device.activate()
        perception = _perception(scenario, registry, devices, streams["perception"])
        description = devices.describe(scenario.period, perception.signals())
        controller = construct(scenario.controller, "controller", registry, description)
        opened.append(controller)
        controller.reset(np.random.default_rng(streams["controller"]))
        task = construct(scenario.task, "task", registry)
        try:
            task.reset(description, np.random.default_rng(streams["task"]), plant, perception)
        except ConfigError as exc:  # a parameter that does not fit this rig
            raise exc.at("task") from exc
    except BaseException:
        for device in devices.present().values():
            device.close()
        for item in reversed(opened):
            item.close()
        raise
    return Rig(plant, drivers, devices, perception, description, controller, task)


def reset(rig: Rig, seed: int) -> None:
    """Start the built rig afresh as :func:`build` would for scenario seed ``seed``: the
    plant, the perception stage, the controller and the task, each from its own stream
    (devices stay active; a learning controller keeps what it learned)."""
    streams = seed_streams(seed)
    if rig.plant is not None:
        rig.plant.reset(plant_seed(seed))
    camera = rig.devices.camera
    rig.perception.reset(camera.intrinsics if camera else None,
                         np.random.default_rng(streams["perception"]))
    rig.controller.reset(np.random.default_rng(streams["controller"]))
    rig.task.reset(rig.description, np.random.default_rng(streams["task"]), rig.plant,
                   rig.perception)


def _perception(scenario: Scenario, registry: Registry, devices: DeviceSet,
                stream: np.random.SeedSequence) -> Perception:
    perceivers: dict[str, Perceiver] = {
        label: construct(config, f"perception.{label}", registry)
        for label, config in scenario.perception.items()}
    if perceivers and devices.camera is None:
        raise ConfigError("the scenario has perceivers but the rig has no camera; remove "
                          "the [perception] tables or choose a rig with a camera",
                          path="perception")
    stage = Perception(perceivers)
    stage.reset(devices.camera.intrinsics if devices.camera else None,
                np.random.default_rng(stream))
    return stage
