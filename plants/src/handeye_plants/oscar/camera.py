"""The eye-in-hand camera: a pinhole in the gripper looking down at a dark table.

480×512 px, 8 bit, a frame every 40 ms (thesis 3.1, C.3.2). The white object (a disc on
the table) is drawn with OpenCV into a real image, with the lens effects of section 3.1.2,
each of which can be switched off: the image plane tilted by 5°, the optical centre
offset by (46, 30) px, radial distortion ``r_d = r(1 + k1 r² + k2 r⁴)`` (r in px,
k1 = 6.24e-7, k2 = −4.97e-13), blur of the edge (Gaussian), discretisation into pixels,
and stochastic position noise σx ≈ 0.010·√A, σy ≈ 0.016·√A px.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["LensEffects", "render", "project"]

WIDTH, HEIGHT = 512, 480
FOCAL = 700.0
"""Focal length [px] (assumed: a ≈ 40° field of view)."""
K1, K2 = 6.24e-7, -4.97e-13
OFFSET = (46.0, 30.0)
TILT = math.radians(5.0)
TABLE, OBJECT = 20, 255


@dataclass(frozen=True)
class LensEffects:
    """Which lens effects are on."""

    tilt: bool = True
    offset: bool = True
    distortion: bool = True
    blur: bool = True
    noise: bool = True
    noise_level: float = 1.0
    """Factor on the position noise (thesis 5.6.1's level l; 1 is chapter 3's)."""


def project(points_camera: FloatArray, effects: LensEffects) -> FloatArray:
    """Pixel coordinates (N, 2) of points (N, 3) in the camera frame [m] (z forward)."""
    p = np.asarray(points_camera, dtype=float)
    if effects.tilt:  # the image plane is tilted about the image x axis
        c, s = math.cos(TILT), math.sin(TILT)
        p = np.column_stack([p[:, 0], c * p[:, 1] - s * p[:, 2], s * p[:, 1] + c * p[:, 2]])
    u = FOCAL * p[:, 0] / p[:, 2]
    v = FOCAL * p[:, 1] / p[:, 2]
    if effects.distortion:
        r2 = u * u + v * v
        scale = 1 + K1 * r2 + K2 * r2 * r2
        u, v = u * scale, v * scale
    cx, cy = WIDTH / 2, HEIGHT / 2
    if effects.offset:
        cx, cy = cx + OFFSET[0], cy + OFFSET[1]
    return np.column_stack([cx + u, cy + v])


def render(T_base_camera: FloatArray, centre: FloatArray, radius: float,
           effects: LensEffects, rng: np.random.Generator) -> np.ndarray:
    """An 8-bit image (480, 512) of a white disc of ``radius`` [m] at ``centre`` (x, y) on
    the table (z = 0), seen from the camera at ``T_base_camera`` (4, 4)."""
    image = np.full((HEIGHT, WIDTH), TABLE, dtype=np.uint8)
    angles = np.linspace(0.0, 2 * math.pi, 96, endpoint=False)
    rim = np.column_stack([centre[0] + radius * np.cos(angles),
                           centre[1] + radius * np.sin(angles), np.zeros(angles.size)])
    rotation, origin = T_base_camera[:3, :3], T_base_camera[:3, 3]
    in_camera = (rim - origin) @ rotation  # = R^T (p − t) for each row
    if np.any(in_camera[:, 2] <= 0.01):
        return image  # the object is behind or at the lens
    pixels = project(in_camera, effects)
    if effects.noise:
        area = cv2.contourArea(pixels.astype(np.float32))
        sigma = effects.noise_level * np.array([0.010, 0.016]) * math.sqrt(max(area, 0.0))
        pixels = pixels + rng.normal(0.0, 1.0, 2) * sigma
    shift = 4  # sub-pixel vertices: 1/16 px
    polygon = np.round(pixels * (1 << shift)).astype(np.int32)
    if np.all(np.abs(polygon) < 2**28):
        cv2.fillPoly(image, [polygon], OBJECT, lineType=cv2.LINE_AA, shift=shift)
    if effects.blur:
        return np.asarray(cv2.GaussianBlur(image, (5, 5), 1.0), dtype=np.uint8)
    return image
