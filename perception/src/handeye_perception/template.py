"""The ``template`` perceiver: image motion between frames and tracked target templates.

Seed 003, section II-B: between successive frames (20 Hz) the camera turns little, so
the scene's motion in the image is a translation, measured by matching a block of the
previous frame in the new one (normalised cross-correlation, eq. 6-7;
:func:`~handeye_perception.matching.match`). The block is cut again from every frame
(the estimate is chained, as in the paper). Targets are points picked in the first
frame: a template around each is cut there and found again in every frame, near where
the last position plus the frame's motion puts it; a target that is not found (score
below ``min_score``) or whose template would stick out of the frame there keeps that
dead-reckoned position and is reported not visible.

All positions are relative to the image centre (x right, y down) [px], as for ``blob``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any, Literal

import cv2
import numpy as np

from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perceiver
from handeye_hal.signals import Signal
from handeye_hal.types import Attention, CameraIntrinsics, Frame
from handeye_perception.matching import match

__all__ = ["TemplatePerceiver"]

DEFAULT_MIN_SCORE = {"ccorr_normed": 0.95, "ccoeff_normed": 0.5}


class TemplatePerceiver(Perceiver):
    """The ``template`` perceiver (seed 003, eq. 6-7).

    Features: ``motion`` (Δx, Δy) [px] of the scene since the previous frame (NaN for
    the first frame and when the match is poor), ``motion_score``; with targets,
    ``targets`` (K, 2) [px from the image centre], ``target_visible`` (K,) and
    ``target_score`` (K,).

    Parameters
    ----------
    block : int
        Side of the block matched between frames [px] (cut at the image centre). The paper
        gives none; 64 px, measured on the soft manipulator's frames turned 5° between
        them: 1.4 px of error against 2.5 px with 100 px blocks (benchmarks/vision.py).
    search : int
        Margin around the block's place searched in the next frame [px]; 0 searches the
        whole frame (the paper).
    method : "ccorr_normed" or "ccoeff_normed"
        The paper's normalised cross-correlation, or its zero-mean variant.
    subpixel : bool
        Refine each peak with a parabola (a fraction of a pixel).
    targets : list of [x, y]
        Points picked in the first frame [px from the image centre].
    target_block : int
        Side of a target's template [px] (the paper: 100).
    target_search : int
        Margin around a target's predicted place searched for it [px].
    min_score : float
        Correlation below which a match counts as lost (default 0.95 for
        ``ccorr_normed``, 0.5 for ``ccoeff_normed``).
    min_contrast : float
        A block whose grey levels spread less than this (standard deviation) has nothing
        to match (a view off the scene, or into the dark): its motion is NaN.
    """

    conformance = MappingProxyType({"block": 24, "target_block": 16, "target_search": 8,
                                    "targets": [[0.0, 0.0], [-20.0, 10.0]]})

    def __init__(self, *, block: int = 64, search: int = 0,
                 method: Literal["ccorr_normed", "ccoeff_normed"] = "ccorr_normed",
                 subpixel: bool = True, targets: Sequence[Sequence[float]] = (),
                 target_block: int = 100, target_search: int = 60,
                 min_score: float | None = None, min_contrast: float = 4.0) -> None:
        for key, value, low in (("block", block, 8), ("target_block", target_block, 8),
                                ("search", search, 0), ("target_search", target_search, 1)):
            if value < low:
                raise ConfigError(f"must be >= {low}, got {value}", path=key)
        points = np.asarray(targets, dtype=float).reshape(-1, 2) if len(targets) else \
            np.zeros((0, 2))
        if not np.all(np.isfinite(points)):
            raise ConfigError("targets must be finite [x, y] pairs", path="targets")
        self.block, self.search, self.method, self.subpixel = block, search, method, subpixel
        self.target_points = points
        self.target_block, self.target_search = target_block, target_search
        self.min_score = DEFAULT_MIN_SCORE[method] if min_score is None else min_score
        self.min_contrast = min_contrast

    def reset(self, camera: CameraIntrinsics, rng: np.random.Generator) -> None:
        super().reset(camera, rng)
        size = min(camera.width, camera.height)
        if self.block > size or self.target_block > size:
            raise ConfigError(f"blocks of {max(self.block, self.target_block)} px do not fit "
                              f"the camera's {camera.width} × {camera.height} px frames")
        reach = np.array([camera.width, camera.height]) / 2 - self.target_block // 2
        outside = np.any(np.abs(self.target_points) > reach, axis=1)
        if np.any(outside):
            raise ConfigError(f"target {self.target_points[np.argmax(outside)].tolist()}: its "
                              f"{self.target_block} px template must lie inside the "
                              f"{camera.width} × {camera.height} px frame (|x| <= "
                              f"{reach[0]:g}, |y| <= {reach[1]:g})", path="targets")
        self._previous: np.ndarray | None = None
        self._last: tuple[int, Mapping[str, Any]] | None = None
        self._templates: list[np.ndarray] = []
        self._positions = self.target_points.copy()

    def signals(self) -> tuple[Signal, ...]:
        signals = [Signal("motion", "px", "the scene's motion in the image since the "
                          "previous frame (NaN: first frame or lost)", (2,), ("x", "y")),
                   Signal("motion_score", "1", "correlation of the motion match")]
        k = len(self.target_points)
        if k:
            signals += [Signal("targets", "px", "target positions (x, y) from the image "
                               "centre (dead-reckoned when not visible)", (k, 2)),
                        Signal("target_visible", "1", "1 where the target was found", (k,),
                               tuple(f"t{i + 1}" for i in range(k))),
                        Signal("target_score", "1", "correlation of each target's match",
                               (k,), tuple(f"t{i + 1}" for i in range(k)))]
        return tuple(signals)

    def _perceive(self, frame: Frame, attention: Attention | None) -> Mapping[str, Any]:
        if self._last is not None and self._last[0] == frame.sequence:
            return self._last[1]  # a frame is measured once: the motion is since the last
        grey = frame.image if frame.image.ndim == 2 else \
            cv2.cvtColor(frame.image, cv2.COLOR_RGB2GRAY)
        motion, score = self._motion(grey)
        out: dict[str, Any] = {"motion": motion, "motion_score": score}
        if len(self.target_points):
            out.update(self._track(grey, motion))
        self._previous = grey
        self._last = (frame.sequence, out)
        return out

    def _centre(self, grey: np.ndarray) -> np.ndarray:
        return np.array([grey.shape[1], grey.shape[0]], dtype=float) / 2

    def _motion(self, grey: np.ndarray) -> tuple[np.ndarray, float]:
        nan = np.full(2, math.nan)
        if self._previous is None:
            return nan, math.nan
        b = self.block
        x0, y0 = (self._centre(grey) - b / 2).astype(int)
        template = self._previous[y0:y0 + b, x0:x0 + b]
        if float(np.std(template)) < self.min_contrast:
            return nan, math.nan
        m = self.search
        region = (0, 0, grey.shape[1], grey.shape[0]) if m == 0 else \
            (x0 - m, y0 - m, x0 + b + m, y0 + b + m)
        found = match(grey, template, region, method=self.method, subpixel=self.subpixel)
        if found is None or not found.score >= self.min_score:
            return nan, found.score if found else math.nan
        return np.array([found.x - x0, found.y - y0]), found.score

    def _track(self, grey: np.ndarray, motion: np.ndarray) -> dict[str, Any]:
        centre = self._centre(grey)
        half = self.target_block // 2
        k = len(self.target_points)
        visible, scores = np.zeros(k), np.full(k, math.nan)
        if not self._templates:  # the first frame: cut the templates where picked
            for i, point in enumerate(self._positions):
                x0, y0 = (centre + point).astype(int) - half
                self._templates.append(grey[y0:y0 + 2 * half, x0:x0 + 2 * half].copy())
                visible[i], scores[i] = 1.0, 1.0
            return {"targets": self._positions.copy(), "target_visible": visible,
                    "target_score": scores}
        if np.all(np.isfinite(motion)):
            self._positions = self._positions + motion
        for i, template in enumerate(self._templates):
            x0, y0 = (centre + self._positions[i]).astype(int) - half
            if not (0 <= x0 <= grey.shape[1] - 2 * half and 0 <= y0 <= grey.shape[0] - 2 * half):
                continue  # out of view: dead-reckoned only
            m = self.target_search
            found = match(grey, template, (x0 - m, y0 - m, x0 + 2 * half + m,
                                           y0 + 2 * half + m),
                          method=self.method, subpixel=self.subpixel)
            if found is not None:
                scores[i] = found.score
                if found.score >= self.min_score:
                    visible[i] = 1.0
                    self._positions[i] = np.array([found.x, found.y]) + half - centre
        return {"targets": self._positions.copy(), "target_visible": visible,
                "target_score": scores}
