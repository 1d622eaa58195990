"""Build a rig from a scenario: plant, drivers, devices, perception, controller and task.

Seeds: one :class:`numpy.random.SeedSequence` from ``scenario.seed`` is split into
independent streams for the plant, the controller, the task and the perception stage
(in that order, so a stream never changes when another is added), and every random
choice of a run, the learners' initial weights included, comes from them.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handeye_hal.controller import Controller
from handeye_hal.driver import Driver
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.plant import DeviceSet, Plant, Steppable, check_adjustment
from handeye_hal.references import check_needs
from handeye_hal.registry import Registry, default_registry
from handeye_hal.scenario import PluginConfig, Scenario, ShadowConfig
from handeye_hal.shadows import Broadcast, Shadow
from handeye_hal.signal_families import check_family
from handeye_hal.task import Task
from handeye_hal.types import RigDescription

__all__ = ["Rig", "assemble", "build", "plant_seed", "reset", "seed_streams"]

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
    rngs: dict[str, np.random.Generator] = field(default_factory=dict)
    """The generators handed to the controller, the task and the perception stage."""
    shadows: list[Shadow] = field(default_factory=list)
    """Rigs driven beside this one (:mod:`handeye_hal.shadows`); ``plant`` is then a
    :class:`~handeye_hal.shadows.Broadcast` of the primary and their plants."""

    def steppables(self) -> list[Steppable]:
        """What advances with the simulated clock: the plant, then lock-step drivers, then
        each shadow's."""
        plant: list[Steppable] = [self.plant] if self.plant else []
        return plant + [d for d in self.drivers if isinstance(d, Steppable)] + [
            item for shadow in self.shadows for item in shadow.steppables()]

    def release_hardware(self) -> None:
        """Close the drivers, the devices and the plant (idempotent): first thing after the
        last tick, so a unit behind a bus ends in the protocol's order instead of waiting
        out the run's products and faulting on a silent host."""
        self._close_all([*(d.close for d in self.drivers),
                         *(dev.close for dev in self.devices.present().values()),
                         *([self.plant.close] if self.plant else []),
                         *(c for shadow in self.shadows for c in shadow.closers())])

    def close(self) -> None:
        """Close the controller (its learners) and release the hardware; idempotent."""
        self._close_all([self.controller.close])
        self.release_hardware()

    @staticmethod
    def _close_all(closers: list[Callable[[], None]]) -> None:
        errors = []
        for closer in closers:
            try:
                closer()
            except Exception as exc:  # close everything even if one part fails
                errors.append(exc)
        if errors:
            log.warning("errors while closing the rig: %s", "; ".join(map(str, errors)))


def build(scenario: Scenario, *, registry: Registry | None = None,
          run_directory: Any = None) -> Rig:
    """Build and activate plant, drivers, devices, perception, controller and task, and the
    scenario's shadows beside them."""
    registry = registry or default_registry
    opened: list[Any] = []
    try:
        plant, drivers, devices = _parts(scenario.plant, scenario.drivers, "", scenario.seed,
                                         registry, run_directory, opened)
        if scenario.perception and devices.camera is None:
            raise ConfigError("the scenario has perceivers but the rig has no camera; remove "
                              "the [perception] tables or choose a rig with a camera",
                              path="perception")
        shadows = [_shadow(config, f"shadows[{i}].", scenario, registry, run_directory,
                           opened) for i, config in enumerate(scenario.shadows)]
        for i, shadow in enumerate(shadows):
            _check_shadow(shadow, devices, f"shadows[{i}]")
        if shadows and plant is not None:
            plant = Broadcast(plant, [s.plant for s in shadows if s.plant is not None])
        rig = assemble(
            plant, devices, _perception(scenario, registry), scenario.period,
            lambda description: construct(scenario.controller, "controller", registry,
                                          description),
            lambda: construct(scenario.task, "task", registry), scenario.seed,
            drivers=drivers)
        rig.shadows = shadows
        if plant is not None and plant.described_at_connection:
            _check_events(scenario, plant)
        return rig
    except BaseException:
        for item in reversed(opened):
            item.close()
        raise


def _check_events(scenario: Scenario, plant: Plant) -> None:
    """The events against what a served plant offers, now that it is connected."""
    for i, event in enumerate(scenario.events):
        for name, value in event.changes.items():
            try:
                check_adjustment("the served plant", plant.adjustable, name, value)
            except ConfigError as exc:
                raise exc.at(f"events[{i}].set.{name}") from exc


def _parts(plant_config: PluginConfig | None, driver_configs: Sequence[PluginConfig],
           where: str, seed: int, registry: Registry, run_directory: Any,
           opened: list[Any]) -> tuple[Plant | None, list[Driver], DeviceSet]:
    """A rig's plant (reset) and drivers, and the devices they give, each added to
    ``opened`` as it is built."""
    plant: Plant | None = None
    drivers: list[Driver] = []
    devices = DeviceSet()
    if plant_config is not None:
        plant = construct(plant_config, f"{where}plant", registry)
        opened.append(plant)
        plant.reset(plant_seed(seed))
        devices = plant.devices
    for i, config in enumerate(driver_configs):
        driver = construct(config, f"{where}drivers[{i}]", registry)
        opened.append(driver)
        if run_directory is not None:
            driver.attach_run_directory(run_directory)
        drivers.append(driver)
        devices = devices.overridden_by(driver.devices)
    return plant, drivers, devices


def _perception(scenario: Scenario, registry: Registry) -> Perception:
    return Perception({label: construct(config, f"perception.{label}", registry)
                       for label, config in scenario.perception.items()})


def _shadow(config: ShadowConfig, where: str, scenario: Scenario, registry: Registry,
            run_directory: Any, opened: list[Any]) -> Shadow:
    """A shadow rig, its devices active and its perception (the primary's perceivers,
    built anew) reset on the perception stream the primary's gets."""
    trace = None if run_directory is None else Path(run_directory) / "shadows" / config.name
    if trace is not None and config.drivers:
        trace.mkdir(parents=True, exist_ok=True)  # its bus trace beside, not over, the primary's
    plant, drivers, devices = _parts(config.plant, config.drivers, where, scenario.seed,
                                     registry, trace, opened)
    for device in devices.present().values():
        opened.append(device)
        device.activate()
    perception = _perception(scenario, registry)
    if perception.perceivers and devices.camera is None:
        raise ConfigError("the scenario has perceivers but this shadow has no camera",
                          path=where.rstrip("."))
    _reset_perception(perception, devices, scenario.seed)
    return Shadow(config.name, plant, drivers, devices, perception)


def _check_shadow(shadow: Shadow, primary: DeviceSet, where: str) -> None:
    """A shadow must take what the primary takes: the same roles, joints and channels."""
    mine = shadow.devices
    for role in ("robot", "valves", "gripper"):
        if (getattr(primary, role) is None) != (getattr(mine, role) is None):
            has = "has" if getattr(mine, role) is not None else "has no"
            raise ConfigError(f"shadow {shadow.name!r} {has} {role} and the primary rig "
                              f"{'does not' if has == 'has' else 'does'}: a shadow gets the "
                              "primary's commands, so it needs its devices", path=where)
    if primary.robot is not None and mine.robot is not None and \
            primary.robot.joint_names != mine.robot.joint_names:
        raise ConfigError(f"shadow {shadow.name!r} has the joints "
                          f"{', '.join(mine.robot.joint_names)}, the primary "
                          f"{', '.join(primary.robot.joint_names)}", path=where)
    if primary.valves is not None and mine.valves is not None and \
            primary.valves.channel_names != mine.valves.channel_names:
        raise ConfigError(f"shadow {shadow.name!r} has the valve channels "
                          f"{', '.join(mine.valves.channel_names)}, the primary "
                          f"{', '.join(primary.valves.channel_names)}", path=where)


def _reset_perception(perception: Perception, devices: DeviceSet, seed: int) -> None:
    perception.reset(devices.camera.intrinsics if devices.camera else None,
                     np.random.default_rng(seed_streams(seed)["perception"]))


def assemble(plant: Plant | None, devices: DeviceSet, perception: Perception, period: float,
             make_controller: Callable[[RigDescription], Controller],
             make_task: Callable[[], Task], seed: int, *,
             drivers: Sequence[Driver] = ()) -> Rig:
    """The one rig factory: activate ``devices``, reset ``perception`` on the camera, describe
    the rig, then build and reset the controller and the task, each from its seed stream of
    scenario seed ``seed`` (:func:`seed_streams`), and check that the task's reference
    fields offer what the controller reads and that the controller publishes the signal
    family the task judges. The plant is reset by the caller.

    On any error the devices and the controller are closed again (the plant and the
    drivers stay the caller's).
    """
    streams = seed_streams(seed)
    rngs = {role: np.random.default_rng(streams[role])
            for role in ("controller", "task", "perception")}
    controller: Controller | None = None
    try:
        for device in devices.present().values():
            device.activate()
        perception.reset(devices.camera.intrinsics if devices.camera else None,
                         rngs["perception"])
        description = devices.describe(period, perception.signals())
        controller = make_controller(description)
        controller.reset(rngs["controller"])
        task = make_task()
        try:
            task.reset(description, rngs["task"], plant, perception)
        except ConfigError as exc:  # a parameter that does not fit this rig
            raise exc.at("task") from exc
        check_needs(type(controller).__name__, controller.needs_reference,
                    type(task).__name__, task.reference_fields())
        check_family(type(task).__name__, task.judges, type(controller).__name__,
                     controller.publishes, controller.signals())
    except BaseException:
        for device in devices.present().values():
            device.close()
        if controller is not None:
            controller.close()
        raise
    return Rig(plant, list(drivers), devices, perception, description, controller, task, rngs)


def reset(rig: Rig, seed: int) -> None:
    """Start the built rig afresh as :func:`build` would for scenario seed ``seed``: the
    plant, the perception stage, the controller and the task, each from its own stream
    (devices stay active; a learning controller keeps what it learned)."""
    streams = seed_streams(seed)
    if rig.plant is not None:
        rig.plant.reset(plant_seed(seed))
    rig.rngs = {role: np.random.default_rng(streams[role])
                for role in ("controller", "task", "perception")}
    camera = rig.devices.camera
    rig.perception.reset(camera.intrinsics if camera else None, rig.rngs["perception"])
    rig.controller.reset(rig.rngs["controller"])
    rig.task.reset(rig.description, rig.rngs["task"], rig.plant, rig.perception)
    for shadow in rig.shadows:  # their plants were reset with the primary (Broadcast)
        _reset_perception(shadow.perception, shadow.devices, seed)
