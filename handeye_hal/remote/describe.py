"""A served plant's description and its readings as plain wire data, and back.

The server describes its plant once, in its answer to ``hello``: the devices by role with
everything a :class:`~handeye_hal.types.RigDescription` is built from, the ground-truth
signals, the scene capabilities, the adjustable quantities and whether it is stochastic.
Readings (``sense``) and frames go as maps of arrays.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from handeye_hal.plant import Adjustable, Plant
from handeye_hal.remote.wire import WireError
from handeye_hal.signals import Signal
from handeye_hal.types import (
    CameraIntrinsics,
    CommandMode,
    Frame,
    JointLimits,
    JointState,
    PressureState,
    ValveState,
    ValveStatus,
)

__all__ = ["describe_plant", "frame_from_wire", "frame_to_wire", "limits_from_wire",
           "intrinsics_from_wire", "readings", "signal_from_wire"]


def describe_plant(plant: Plant, name: str) -> dict[str, Any]:
    """What a client needs to stand in for ``plant`` (registered as ``name``)."""
    devices: dict[str, Any] = {}
    robot, camera, valves, gripper = (plant.devices.robot, plant.devices.camera,
                                      plant.devices.valves, plant.devices.gripper)
    if robot is not None:
        limits = robot.joint_limits
        devices["robot"] = {
            "name": robot.name, "joints": list(robot.joint_names),
            "units": list(robot.joint_units),
            "modes": sorted(mode.value for mode in robot.command_modes),
            "lower": limits.lower, "upper": limits.upper,
            "max_velocity": limits.max_velocity,
            "max_acceleration": limits.max_acceleration}
    if camera is not None:
        k = camera.intrinsics
        devices["camera"] = {"name": camera.name, "width": k.width, "height": k.height,
                             "K": k.K, "distortion": k.distortion,
                             "frame_period": k.frame_period, "channels": k.channels}
    if valves is not None:
        low, high = valves.pressure_range
        devices["valves"] = {"name": valves.name, "channels": list(valves.channel_names),
                             "low": low, "high": high, "bits": valves.resolution_bits}
    if gripper is not None:
        devices["gripper"] = {"name": gripper.name}
    return {
        "plant": name, "class": type(plant).__name__, "stochastic": bool(plant.stochastic),
        "truth_waits_for_step": bool(plant.truth_waits_for_step),
        "scene": sorted(plant.scene),
        "adjustable": {key: [a.unit, a.description, a.low, a.high]
                       for key, a in plant.adjustable.items()},
        "signals": [[s.name, s.unit, s.description, list(s.shape), list(s.labels),
                     list(s.levels)] for s in plant.signals()],
        "devices": devices,
    }


def signal_from_wire(item: Any) -> Signal:
    name, unit, description, shape, labels, levels = item
    return Signal(str(name), str(unit), str(description), tuple(int(n) for n in shape),
                  tuple(map(str, labels)), tuple(map(str, levels)))


def adjustable_from_wire(table: Mapping[str, Any]) -> dict[str, Adjustable]:
    return {str(key): Adjustable(str(unit), str(text), float(low), float(high))
            for key, (unit, text, low, high) in table.items()}


def limits_from_wire(robot: Mapping[str, Any]) -> JointLimits:
    return JointLimits(lower=robot["lower"], upper=robot["upper"],
                       max_velocity=robot["max_velocity"],
                       max_acceleration=robot["max_acceleration"])


def modes_from_wire(robot: Mapping[str, Any]) -> frozenset[CommandMode]:
    return frozenset(CommandMode(mode) for mode in robot["modes"])


def intrinsics_from_wire(camera: Mapping[str, Any]) -> CameraIntrinsics:
    return CameraIntrinsics(width=int(camera["width"]), height=int(camera["height"]),
                            K=camera["K"], distortion=camera["distortion"],
                            frame_period=float(camera["frame_period"]),
                            channels=int(camera["channels"]))


def frame_to_wire(frame: Frame, with_image: bool = True) -> dict[str, Any]:
    out: dict[str, Any] = {"t": frame.t, "sequence": frame.sequence}
    if with_image:
        out["image"] = frame.image
        if frame.features:  # a feature-sensing camera's measurements come with the frame
            out["features"] = {k: np.asarray(v) for k, v in frame.features.items()}
    return out


def frame_from_wire(data: Mapping[str, Any], cached: Frame | None) -> Frame:
    """A frame from the wire; without an image, the cached frame of the same sequence."""
    if "image" in data:
        image = np.asarray(data["image"], dtype=np.uint8)
        image.setflags(write=False)
        features = data.get("features", {})
        if not isinstance(features, Mapping):
            raise WireError(f"a frame's features must be a map, got {type(features).__name__}")
        return Frame(t=float(data["t"]), image=image, sequence=int(data["sequence"]),
                     features={str(k): np.asarray(v) for k, v in features.items()})
    if cached is None or cached.sequence != data["sequence"]:
        raise WireError(f"frame {data.get('sequence')} came without its image, and it is not "
                        "the frame this side holds")
    return cached


def readings(plant: Plant, last_sequence: int | None, truth: bool) -> dict[str, Any]:
    """Every device's reading now, and with ``truth`` the ground truth; the camera's image
    only when its frame is not ``last_sequence`` (the client holds that one)."""
    devices = plant.devices
    out: dict[str, Any] = {"time": plant.time}
    if truth:
        out["truth"] = {k: np.asarray(v) for k, v in plant.truth().items()}
    if devices.robot is not None:
        state = devices.robot.read_state()
        out["joints"] = {"t": state.t, "q": state.q, "dq": state.dq}
    if devices.camera is not None:
        frame = devices.camera.capture()
        out["frame"] = frame_to_wire(frame, frame.sequence != last_sequence)
    if devices.valves is not None:
        pressures = devices.valves.read_pressures()
        status = devices.valves.status()
        out["pressures"] = {"t": pressures.t, "p": pressures.p}
        out["status"] = {"state": status.state.value, "faults": list(status.faults),
                         "clamped": list(status.clamped)}
    if devices.gripper is not None:
        out["gripper"] = bool(devices.gripper.active)
    return out


def joints_from_wire(data: Mapping[str, Any]) -> JointState:
    return JointState(t=float(data["t"]), q=data["q"], dq=data["dq"])


def pressures_from_wire(data: Mapping[str, Any]) -> PressureState:
    return PressureState(t=float(data["t"]), p=data["p"])


def status_from_wire(data: Mapping[str, Any]) -> ValveStatus:
    return ValveStatus(ValveState(data["state"]), tuple(map(str, data["faults"])),
                       tuple(bool(c) for c in data["clamped"]))
