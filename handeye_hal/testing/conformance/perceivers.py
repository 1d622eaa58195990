"""Conformance check of a :class:`~handeye_hal.perception.Perceiver` on a fake camera."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from handeye_hal.perception import Perceiver
from handeye_hal.signals import check_values
from handeye_hal.testing.conformance.controllers import rig_for
from handeye_hal.testing.conformance.report import Report, require
from handeye_hal.types import Attention, CommandMode, JointCommand

__all__ = ["check_perceiver"]


def check_perceiver(factory: Callable[..., Perceiver], params: dict[str, Any] | None = None
                    ) -> Report:
    """Check a :class:`Perceiver`: declared features of the declared shapes for every
    frame of a camera whose disc moves, the same features for the same frame, and (if it
    attends) attention accepted."""
    report = Report(f"perceiver {getattr(factory, '__name__', factory)!s}")
    # a perceiver that reads the scene gets a camera that senses it
    plant = rig_for(frozenset({"robot", "camera"}),
                    sensed_features=getattr(factory, "reads", "frame") == "scene")
    try:
        camera, robot = plant.devices.camera, plant.devices.robot
        assert camera is not None and robot is not None
        camera.activate()
        robot.activate()
        perceiver = factory(**(params or {}))
        with report.check("resets and declares its features"):
            perceiver.reset(camera.intrinsics, np.random.default_rng(0))
            require(len(perceiver.signals()) > 0, "declares no features")
        with report.check("every frame gives the declared features"):
            robot.command(JointCommand(CommandMode.POSITION, np.array([0.3, -0.2, 0.0])))
            for _ in range(20):
                plant.step(0.04)
                features = perceiver.perceive(camera.capture())
                check_values(type(perceiver).__name__, perceiver.signals(), features)
        with report.check("the same frame gives the same features"):
            frame = camera.capture()
            fresh = factory(**(params or {}))
            fresh.reset(camera.intrinsics, np.random.default_rng(0))
            a, b = fresh.perceive(frame), fresh.perceive(frame)
            require(all(np.array_equal(a[k], b[k], equal_nan=True) for k in a),
                    "features of one frame differ between two calls")
        if perceiver.attends:
            with report.check("attention is accepted"):
                features = perceiver.perceive(camera.capture(),
                                              Attention(np.array([10.0, -5.0])))
                check_values(type(perceiver).__name__, perceiver.signals(), features)
    finally:
        plant.close()
    return report
