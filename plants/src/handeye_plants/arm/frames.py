"""Poses the arm plant builds from its set-up: a fixed camera's, a URDF-style offset."""

from __future__ import annotations

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_plants.arm.chain import motion

__all__ = ["look_at", "offset_pose"]


def look_at(position: FloatArray, target: FloatArray) -> FloatArray:
    """``T_base_camera`` (4, 4) of a camera at ``position`` (3,) [m] looking at ``target``
    (3,): z forward, image y as close to the base's −z as the view allows."""
    z = np.asarray(target, dtype=float) - np.asarray(position, dtype=float)
    if not np.linalg.norm(z) > 0:
        raise ConfigError("a fixed camera must look at a point other than its position")
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.999 else np.array([1.0, 0.0, 0.0])
    y = -up + (up @ z) * z
    y /= np.linalg.norm(y)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([np.cross(y, z), y, z])
    pose[:3, 3] = position
    return pose


def offset_pose(xyz: FloatArray, rpy: FloatArray) -> FloatArray:
    """The URDF-style transform: a shift ``xyz`` [m], then turns about x, y, z [rad]
    (R = Rz(yaw) · Ry(pitch) · Rx(roll))."""
    pose = (motion("revolute", np.array([0.0, 0.0, 1.0]), float(rpy[2]))
            @ motion("revolute", np.array([0.0, 1.0, 0.0]), float(rpy[1]))
            @ motion("revolute", np.array([1.0, 0.0, 0.0]), float(rpy[0])))
    pose[:3, 3] = xyz
    return pose
