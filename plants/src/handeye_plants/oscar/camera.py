"""The eye-in-hand camera: a pinhole in the gripper looking down at a dark table.

480×512 px, 8 bit, a frame every 40 ms (thesis 3.1, C.3.2). The white object (a disc on
the table) is drawn with OpenCV into a real image, with the lens effects of section 3.1.2,
each of which can be switched off: the image plane tilted by 5°, the optical centre
offset by (46, 30) px, radial distortion ``r_d = r(1 + k1 r² + k2 r⁴)`` (r in px,
k1 = 6.24e-7, k2 = −4.97e-13), blur of the edge (Gaussian), discretisation into pixels,
and stochastic position noise σx ≈ 0.010·√A, σy ≈ 0.016·√A px. With ``exact_coverage``
each pixel's grey level is the disc's exact share of its area (the polygon filled at 2-8×
the resolution and averaged back); OpenCV's anti-aliased fill only approximates that
share, so the area of a disc moving by fractions of a pixel flickers by 0.2-1 %, which
swamps the change of area one tick of acceleration makes (time to contact, thesis 5.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.types import CameraIntrinsics

__all__ = ["LensEffects", "intrinsics", "measure", "render", "project"]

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
    exact_coverage: bool = False
    """Pixels take the disc's exact share of their area (else OpenCV's anti-aliasing)."""


def intrinsics(frame_period: float) -> CameraIntrinsics:
    """The camera's size, matrix (focal length, the geometric image centre) and radial
    distortion, with a frame every ``frame_period`` [s]."""
    k = np.array([[FOCAL, 0, WIDTH / 2], [0, FOCAL, HEIGHT / 2], [0, 0, 1.0]])
    return CameraIntrinsics(width=WIDTH, height=HEIGHT, K=k, distortion=np.array([K1, K2]),
                            frame_period=frame_period)


SUPERSAMPLE = 8
"""Most sub-pixels per pixel and axis of the exact-coverage fill (1/64 px² steps)."""
FINE_SIDE = 640
"""Sub-pixels along the longer side of the fill's box: a larger disc gets fewer per pixel
(at least 2), its area's relative precision being as good with coarser steps."""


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


def _rim(T_base_camera: FloatArray, centre: FloatArray, radius: float) -> FloatArray:
    """The disc's rim (96, 3) in the camera frame [m]."""
    angles = np.linspace(0.0, 2 * math.pi, 96, endpoint=False)
    rim = np.column_stack([centre[0] + radius * np.cos(angles),
                           centre[1] + radius * np.sin(angles), np.zeros(angles.size)])
    rotation, origin = T_base_camera[:3, :3], T_base_camera[:3, 3]
    return (rim - origin) @ rotation  # = R^T (p − t) for each row


def _position_noise(pixels: FloatArray, effects: LensEffects,
                    rng: np.random.Generator) -> FloatArray:
    """The rim shifted by the frame's position noise (section 3.1.2), if it is on."""
    if not effects.noise:
        return pixels
    area = cv2.contourArea(pixels.astype(np.float32))
    sigma = effects.noise_level * np.array([0.010, 0.016]) * math.sqrt(max(area, 0.0))
    return pixels + rng.normal(0.0, 1.0, 2) * sigma


NEAREST = 1e-4
"""Nearest a rim point may be to the lens for the feature sensor to measure the disc [m]."""


def measure(T_base_camera: FloatArray, centre: FloatArray, radius: float,
            effects: LensEffects, rng: np.random.Generator,
            frame_edge: bool = True) -> dict[str, FloatArray]:
    """What a feature sensor reports instead of an image (simmel's camera, thesis
    appendix E): the projected disc's exact centre (its centroid, [px from the image
    centre], as the moments of a perfectly rendered and measured disc give) and area
    [px^2], from the same rim, lens model and position noise as :func:`render`.

    With ``frame_edge`` the sensor sees what lies inside the image: the polygon is cut at
    the image's border (``complete`` 0 when it was); without it the whole disc is measured
    however near (an unbounded image plane), ``complete`` always 1. ``visible`` is 0 when
    the disc is behind the lens, nearer than :data:`NEAREST`, or outside the image."""
    lost = {"visible": np.array(0.0), "centre": np.full(2, np.nan), "area": np.array(0.0),
            "complete": np.array(0.0)}
    in_camera = _rim(T_base_camera, centre, radius)
    if np.any(in_camera[:, 2] <= NEAREST):
        return lost
    pixels = _position_noise(project(in_camera, effects), effects, rng)
    complete = 1.0
    if frame_edge:
        border = np.array([[-0.5, -0.5], [WIDTH - 0.5, -0.5], [WIDTH - 0.5, HEIGHT - 0.5],
                           [-0.5, HEIGHT - 0.5]])
        inside = np.all((pixels >= -0.5) & (pixels <= border[2]))
        if not inside:
            complete = 0.0
            area, cut = cv2.intersectConvexConvex(pixels.astype(np.float32),
                                                  border.astype(np.float32))
            if cut is None or area <= 0:
                return lost
            pixels = cut.reshape(-1, 2).astype(float)
    x, y = pixels[:, 0], pixels[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y  # the shoelace formula's terms (float64: exact enough)
    area = 0.5 * cross.sum()
    if not abs(area) > 0:
        return lost
    cx = ((x + xn) * cross).sum() / (6 * area)
    cy = ((y + yn) * cross).sum() / (6 * area)
    return {"visible": np.array(1.0),
            "centre": np.array([cx - WIDTH / 2, cy - HEIGHT / 2]),
            "area": np.array(abs(area)), "complete": np.array(complete)}


def render(T_base_camera: FloatArray, centre: FloatArray, radius: float,
           effects: LensEffects, rng: np.random.Generator) -> np.ndarray:
    """An 8-bit image (480, 512) of a white disc of ``radius`` [m] at ``centre`` (x, y) on
    the table (z = 0), seen from the camera at ``T_base_camera`` (4, 4)."""
    image = np.full((HEIGHT, WIDTH), TABLE, dtype=np.uint8)
    in_camera = _rim(T_base_camera, centre, radius)
    if np.any(in_camera[:, 2] <= 0.01):
        return image  # the object is behind or at the lens
    pixels = _position_noise(project(in_camera, effects), effects, rng)
    # a rim projected absurdly far (the disc nearly edge-on at the lens) is not drawn:
    # its fixed-point vertices would overflow
    if effects.exact_coverage:
        if np.all(np.abs(pixels) < 2**20):
            _fill_exact(image, pixels)
    elif np.all(np.abs(pixels) < 2**24):
        shift = 4  # sub-pixel vertices: 1/16 px
        polygon = np.round(pixels * (1 << shift)).astype(np.int32)
        cv2.fillPoly(image, [polygon], OBJECT, lineType=cv2.LINE_AA, shift=shift)
    if effects.blur:
        return np.asarray(cv2.GaussianBlur(image, (5, 5), 1.0), dtype=np.uint8)
    return image


def _fill_exact(image: np.ndarray, pixels: FloatArray) -> None:
    """Draw the polygon ``pixels`` (N, 2) [px] into ``image`` with each pixel's grey level
    from its covered share: filled at 2-``SUPERSAMPLE``× in the polygon's bounding box and
    averaged back (``INTER_AREA``), only where the box is in the image."""
    low = np.maximum(np.floor(pixels.min(axis=0)).astype(int) - 1, 0)
    high = np.minimum(np.ceil(pixels.max(axis=0)).astype(int) + 1, [WIDTH, HEIGHT])
    width, height = high - low
    if width <= 0 or height <= 0:
        return
    factor = int(np.clip(FINE_SIDE // max(width, height), 2, SUPERSAMPLE))
    fine = np.zeros((height * factor, width * factor), dtype=np.uint8)
    shift = 4
    # pixel j covers [j − 1/2, j + 1/2) (its centre at j, as OpenCV's anti-aliased fill and
    # the moments take it), so fine pixel k of the box covers
    # [low − 1/2 + k/factor, low − 1/2 + (k+1)/factor); fillPoly fills it when its centre,
    # fine coordinate k, is inside: a point p is at fine coordinate (p − low + 1/2)·factor − 1/2
    vertices = (pixels - low + 0.5) * factor - 0.5
    cv2.fillPoly(fine, [np.round(vertices * (1 << shift)).astype(np.int32)], 255,
                 lineType=cv2.LINE_8, shift=shift)
    share = cv2.resize(fine.astype(np.float32) / 255.0, (int(width), int(height)),
                       interpolation=cv2.INTER_AREA)
    box = image[low[1]:high[1], low[0]:high[0]]
    box[:] = np.round(box + share * (OBJECT - TABLE)).astype(np.uint8)
