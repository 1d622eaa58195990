"""Conformance checkers for every interface, in the spirit of Gymnasium's ``check_env``.

Each ``check_*`` function exercises one plug-in through its public interface only and
returns a :class:`Report`; ``report.raise_for_problems()`` turns failures into a
:class:`ConformanceError`. :func:`check_plugin` builds a registered plug-in with its default
parameters and runs the matching checker (what ``handeye check NAME`` does).
"""

from __future__ import annotations

from handeye_hal.driver import Driver
from handeye_hal.errors import ConfigError
from handeye_hal.params import bind_parameters
from handeye_hal.registry import Registry, default_registry
from handeye_hal.testing.conformance.controllers import check_controller, rig_for
from handeye_hal.testing.conformance.devices import (
    DEVICE_CHECKS,
    check_camera,
    check_gripper,
    check_robot,
    check_valve,
)
from handeye_hal.testing.conformance.perceivers import check_perceiver
from handeye_hal.testing.conformance.plants import check_plant
from handeye_hal.testing.conformance.report import ConformanceError, Report, require
from handeye_hal.testing.conformance.tasks import check_task

__all__ = [
    "ConformanceError", "Report", "check_camera", "check_controller", "check_driver",
    "check_gripper", "check_perceiver", "check_plant", "check_plugin", "check_robot",
    "check_task", "check_valve", "rig_for",
]


def check_driver(driver: Driver) -> Report:
    """Check the devices a :class:`Driver` provides, then close it."""
    report = Report(f"driver {type(driver).__name__}")
    try:
        devices = driver.devices.present()
        with report.check("provides at least one device"):
            require(bool(devices), "no devices")
        for role, device in devices.items():
            report.extend(DEVICE_CHECKS[role](device, close=False))
    finally:
        with report.check("close is idempotent"):
            driver.close()
            driver.close()
    return report


def check_plugin(kind: str, name: str, registry: Registry | None = None) -> Report:
    """Build the registered plug-in ``name`` of ``kind`` with default parameters and check it."""
    registry = registry or default_registry
    factory = registry.load(kind, name)
    if kind == "controllers":  # the checker binds its own `conformance` parameters
        return check_controller(factory)
    if kind == "plants":  # a plant that needs a description names one in `conformance`
        params = bind_parameters(factory, getattr(factory, "conformance", {}), path=name)
        return check_plant(lambda: factory(**params))
    params = bind_parameters(factory, {}, path=name)
    if kind == "tasks":
        return check_task(factory, registry=registry)
    if kind == "perceivers":  # its own parameters for the fake camera's small frames
        return check_perceiver(factory, {**params, **factory.conformance})
    if kind == "drivers":
        return check_driver(factory(**params))
    raise ConfigError(f"no conformance checker for {kind!r}")
