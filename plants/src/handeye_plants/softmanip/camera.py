"""The endoscopic tip camera: 400 × 400 px, 90° diagonal field of view, LED ring light.

Seed 003 (section III-A): 400 × 400 pixels, 90° diagonal field of view, depth of view
8-150 mm, five LEDs at the tip. The lens is a pinhole (the paper gives no distortion);
the focal length puts the image diagonal at 90°. A frame is the scene plane seen from
the camera's pose through a homography (:func:`plane_homography`), lit by the ring
light (irradiance ``cos i / t²`` from the camera, the endoscope's auto-gain holding the
centre's brightness within a 4× range), blurred (the lens, plus defocus outside the depth
of view) and noisy (Gaussian read noise, 8-bit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_plants.softmanip.scene import Scene

__all__ = ["FOCAL", "SIZE", "LensEffects", "TipCamera", "plane_homography"]

SIZE = 400
FOCAL = (SIZE * math.sqrt(2) / 2) / math.tan(math.radians(45.0))
"""Focal length [px]: the half-diagonal (282.8 px) at 45°."""
NEAR, FAR = 0.008, 0.150
"""Depth of view [m]."""
BACKGROUND = (12, 12, 14)
"""What the camera sees where no plane is (dark: the LEDs light nothing)."""
NOMINAL_DISTANCE = 0.08
"""Distance at which the ring light gives the texture's own brightness [m]."""
GRID = 25
BANK_FIELDS, BANK_MARGIN = 4, 128
"""The lighting is computed on a GRID × GRID lattice and interpolated (it is smooth)."""


@dataclass(frozen=True)
class LensEffects:
    """Which imaging effects are on."""

    lighting: bool = True
    blur: bool = True
    noise: bool = True
    noise_sigma: float = 2.0  # grey levels


def intrinsics_matrix() -> FloatArray:
    return np.array([[FOCAL, 0.0, SIZE / 2], [0.0, FOCAL, SIZE / 2], [0.0, 0.0, 1.0]])


def plane_homography(rotation: FloatArray, position: FloatArray, plane_z: float,
                     scale: float, offset: float) -> FloatArray:
    """H (3, 3) taking an image pixel (u, v, 1) to texture pixels of the plane ``z =
    plane_z`` (base frame), for a camera at ``position`` [m] with axes ``rotation``
    (columns: the camera's x right, y down and z forward in the base frame).

    A pixel's ray is ``d = R·K⁻¹·(u, v, 1)``; it meets the plane at ``p + t·d`` with
    ``t = (plane_z − p_z)/d_z``, so the plane point is ``A·d`` up to scale, with
    ``A = [[h, 0, p_x], [0, h, p_y], [0, 0, 1]]``, ``h = plane_z − p_z``. Texture pixels
    are ``scale·x + offset``.
    """
    h = plane_z - position[2]
    a = np.array([[h, 0.0, position[0]], [0.0, h, position[1]], [0.0, 0.0, 1.0]])
    s = np.array([[scale, 0.0, offset], [0.0, scale, offset], [0.0, 0.0, 1.0]])
    return s @ a @ rotation @ np.linalg.inv(intrinsics_matrix())


class TipCamera:
    """Renders frames of ``scene`` on the plane ``z = plane_z`` (base frame) [m]."""

    def __init__(self, scene: Scene, plane_z: float, effects: LensEffects) -> None:
        self.scene = scene
        self.plane_z = plane_z
        self.effects = effects
        k_inv = np.linalg.inv(intrinsics_matrix())
        lattice = np.linspace(0.0, SIZE - 1.0, GRID)
        u, v = np.meshgrid(lattice, lattice)
        self._rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ k_inv.T  # (G, G, 3)
        self._ray_norms = np.linalg.norm(self._rays, axis=-1)
        self._k_inv = k_inv
        self._bank: tuple[np.ndarray, np.ndarray] | None = None

    def ray_depths(self, rotation: FloatArray, position: FloatArray) -> FloatArray:
        """Distance along each lattice ray to the plane [m] (inf where it misses)."""
        d_z = (self._rays @ rotation.T)[..., 2]
        h = self.plane_z - position[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(d_z > 1e-9, h / d_z, np.inf)
        return np.where(t > 0, t * self._ray_norms, np.inf)

    def render(self, rotation: FloatArray, position: FloatArray,
               noise: np.random.Generator | None) -> np.ndarray:
        """An RGB frame (SIZE, SIZE, 3) uint8 from the camera pose (see
        :func:`plane_homography`); ``noise`` is the frame's stream (its read noise)."""
        depths = self.ray_depths(rotation, position)
        centre = float(depths[GRID // 2, GRID // 2])
        footprint = (centre if math.isfinite(centre) else FAR) / FOCAL
        level = self.scene.level_for(footprint)
        texture = self.scene.levels[level]
        resolution = self.scene.resolution * 2**level
        offset = texture.shape[0] / 2
        homography = plane_homography(rotation, position, self.plane_z, 1 / resolution,
                                      offset)
        image = cv2.warpPerspective(texture, homography, (SIZE, SIZE),
                                    flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=BACKGROUND)
        if not np.all(np.isfinite(depths)):  # the horizon is in view: mask the sky
            image[self._misses(rotation, position)] = BACKGROUND
        if self.effects.lighting:
            image = self._light(image, depths, rotation)
        if self.effects.blur:
            sigma = 0.5 + _defocus(centre)
            image = cv2.GaussianBlur(image, (3, 3) if sigma < 0.8 else (0, 0), sigma)
        if self.effects.noise and noise is not None and self._bank is not None:
            k, dy, dx = noise.integers(len(self._bank[0])), *noise.integers(0, BANK_MARGIN, 2)
            window = (k, slice(dy, dy + SIZE), slice(dx, dx + SIZE))
            # + and − parts in uint8, each a saturating add: 6× faster than one int16 add
            image = cv2.subtract(cv2.add(image, self._bank[0][window]), self._bank[1][window])
        return image

    def seed_noise(self, rng: np.random.Generator) -> None:
        """Draw the bank of read-noise fields for a run. Each frame adds a window of one
        field at an offset drawn from its own stream: per pixel the noise is Gaussian and
        independent between frames (two frames share a window with chance 1/(4·128²)),
        at a tenth of the cost of fresh draws (1.7 ms per frame)."""
        shape = (BANK_FIELDS, SIZE + BANK_MARGIN, SIZE + BANK_MARGIN, 3)
        field = np.clip(np.round(rng.normal(0.0, self.effects.noise_sigma, shape)), -255, 255)
        self._bank = (np.maximum(field, 0).astype(np.uint8),
                      np.maximum(-field, 0).astype(np.uint8))

    def _misses(self, rotation: FloatArray, position: FloatArray) -> np.ndarray:
        """Pixels whose ray does not meet the plane in front of the camera (SIZE, SIZE)."""
        row = (rotation @ self._k_inv)[2]  # d_z as a linear function of (u, v, 1)
        u = np.arange(SIZE, dtype=np.float32)
        d_z = row[0] * u[None, :] + row[1] * u[:, None] + row[2]
        ahead = (self.plane_z - position[2]) > 0
        return (d_z <= 1e-9) if ahead else (d_z >= -1e-9)

    def _light(self, image: np.ndarray, depths: FloatArray, rotation: FloatArray
               ) -> np.ndarray:
        """Irradiance of a light at the camera, ``cos i / t²``, normalised by the auto
        gain (held within [¼, 4] of the nominal distance's)."""
        d_z = np.abs((self._rays @ rotation.T)[..., 2]) / self._ray_norms  # cos i
        with np.errstate(divide="ignore"):
            irradiance = np.where(np.isfinite(depths), d_z / depths**2, 0.0)
        reference = float(irradiance[GRID // 2, GRID // 2])
        nominal = 1.0 / NOMINAL_DISTANCE**2
        gain = 1.0 / min(max(reference, nominal / 4), nominal * 4)
        # as uint8 in units of 1/128 (gains up to 2): a uint8 product is twice as fast
        lattice = np.clip(np.round(irradiance * gain * 128.0), 0.0, 255.0).astype(np.uint8)
        light = cv2.resize(lattice, (SIZE, SIZE), interpolation=cv2.INTER_LINEAR)
        return cv2.multiply(image, cv2.merge([light, light, light]), scale=1.0 / 128.0)


def _defocus(distance: float) -> float:
    """Defocus blur [px] at ``distance`` [m]: none inside the depth of view, growing to
    4 px at twice its far end."""
    if not math.isfinite(distance):
        return 4.0
    if distance > FAR:
        return min(4.0, 4.0 * (distance - FAR) / FAR)
    if distance < NEAR:
        return min(4.0, 4.0 * (NEAR - distance) / NEAR)
    return 0.0
