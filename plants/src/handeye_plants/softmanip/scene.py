"""The LEGO scene the tip camera looks at: a studded plate covered with coloured bricks.

Seed 003 (section III-A) has the camera view "the workspace scene built from LEGO". The
scene is drawn once per ``scene_seed`` as an RGB texture of the plane (0.2 mm per pixel
by default), with an image pyramid so a distant view is not aliased. Bricks of the common
sizes (1×1 to 2×6 studs, 8 mm pitch) in the usual colours are laid on a baseplate,
each with a slightly different shade, light and shadow edges and shaded studs; a fixed
fine speckle (print, dust, scratches) keeps flat brick tops from being featureless, which
is what the real scene's plastic shows to a close camera.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

__all__ = ["Scene", "lego_scene"]

PITCH = 0.008
"""LEGO stud pitch [m]."""
STUD_DIAMETER = 0.0048
BRICKS = ((1, 1), (1, 2), (2, 2), (1, 3), (2, 3), (1, 4), (2, 4), (2, 6))
"""Brick footprints [studs]."""
COLOURS = np.array([
    (201, 26, 9), (0, 85, 191), (242, 205, 55), (35, 120, 65), (255, 255, 255),
    (5, 19, 29), (254, 138, 24), (160, 165, 169), (108, 110, 104), (88, 42, 18),
    (146, 57, 120), (90, 147, 219), (187, 233, 11), (228, 205, 158), (114, 14, 15),
], dtype=float)
"""RGB of common LEGO colours (red, blue, yellow, green, white, black, orange, light and
dark bluish grey, brown, magenta, medium blue, lime, tan, dark red)."""
BASEPLATE = np.array((40, 127, 70), dtype=float)


@dataclass(frozen=True)
class Scene:
    """The plane's texture: ``levels[0]`` at ``resolution`` [m/px], each next level half
    the size; the plane's centre is the texture's centre."""

    levels: tuple[np.ndarray, ...]
    resolution: float
    size: float

    def level_for(self, footprint: float) -> int:
        """The pyramid level whose pixel is just below ``footprint`` [m] (no aliasing)."""
        level = int(np.floor(np.log2(max(footprint / self.resolution, 1.0))))
        return min(level, len(self.levels) - 1)


@lru_cache(maxsize=4)
def lego_scene(seed: int = 0, size: float = 0.4, resolution: float = 2e-4,
               coverage: float = 0.85) -> Scene:
    """The scene of ``seed``: a ``size`` × ``size`` m plate, ``coverage`` of its stud
    cells under bricks."""
    rng = np.random.default_rng(seed)
    cells = round(size / PITCH)
    px = round(PITCH / resolution)  # pixels per stud cell
    image = np.empty((cells * px, cells * px, 3), dtype=np.float32)
    image[:] = BASEPLATE
    top = np.zeros((cells, cells), dtype=np.int16) - 1  # which brick covers a cell
    shades: list[np.ndarray] = []
    order = rng.permutation(cells * cells)
    for flat in order:
        row, col = divmod(int(flat), cells)
        if top[row, col] >= 0 or rng.random() > coverage:
            continue
        h, w = BRICKS[rng.integers(len(BRICKS))]
        if rng.random() < 0.5:
            h, w = w, h
        if row + h > cells or col + w > cells or np.any(top[row:row + h, col:col + w] >= 0):
            h, w = 1, 1
        top[row:row + h, col:col + w] = len(shades)
        colour = COLOURS[rng.integers(len(COLOURS))] * rng.uniform(0.88, 1.08)
        shades.append(colour)
        _brick(image, row * px, col * px, h * px, w * px, colour)
    for row in range(cells):
        for col in range(cells):
            base = shades[top[row, col]] if top[row, col] >= 0 else BASEPLATE
            _stud(image, (col + 0.5) * px, (row + 0.5) * px, STUD_DIAMETER / 2 / resolution,
                  base)
    image += rng.normal(0.0, 5.0, image.shape[:2])[..., None].astype(np.float32)
    scratches = rng.integers(0, image.shape[0], (cells * 3, 4))
    for x0, y0, dx, dy in scratches:
        end = (int(x0 + (dx % 60) - 30), int(y0 + (dy % 60) - 30))
        cv2.line(image, (int(x0), int(y0)), end, (210, 210, 210), 1, cv2.LINE_AA)
    texture = np.clip(image, 0, 255).astype(np.uint8)
    levels: list[np.ndarray] = [texture]
    while min(levels[-1].shape[:2]) > 256:
        levels.append(cv2.pyrDown(levels[-1]))
    for level in levels:
        level.flags.writeable = False
    return Scene(levels=tuple(levels), resolution=resolution, size=cells * PITCH)


def _brick(image: np.ndarray, y: int, x: int, h: int, w: int, colour: np.ndarray) -> None:
    """A brick's top: its colour, a lit upper-left edge, a shadowed lower-right edge and a
    dark gap around it."""
    edge = max(2, h // 40 * 2 + 2)
    image[y:y + h, x:x + w] = colour * 0.35  # the gap
    image[y + 1:y + h - 1, x + 1:x + w - 1] = np.minimum(colour * 1.18 + 12, 255)
    image[y + edge:y + h - 1, x + edge:x + w - 1] = colour * 0.72
    image[y + edge:y + h - edge, x + edge:x + w - edge] = colour


def _stud(image: np.ndarray, cx: float, cy: float, radius: float, colour: np.ndarray
          ) -> None:
    """A stud: its shadow down-right, its side, a lit crescent and its top."""
    scale = 1 << 4  # fixed-point coordinates with 4 fractional bits: sub-pixel studs

    def circle(x: float, y: float, r: float, c: np.ndarray) -> None:
        cv2.circle(image, (int(x * scale), int(y * scale)), int(r * scale),
                   tuple(float(v) for v in np.clip(c, 0, 255)), -1, cv2.LINE_AA, 4)

    circle(cx + 0.15 * radius, cy + 0.15 * radius, radius * 1.05, colour * 0.55)
    circle(cx, cy, radius, colour * 0.85)
    circle(cx - 0.08 * radius, cy - 0.08 * radius, radius * 0.85, colour * 1.15 + 15)
    circle(cx + 0.03 * radius, cy + 0.03 * radius, radius * 0.78, colour)
