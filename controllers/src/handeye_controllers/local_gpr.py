"""``local-gpr``: seed 003's visual servo of a soft robot by local Gaussian processes.

The inverse map Δa = Φ(a, Δz*) (eq. 5) from the actuation a and a wanted image motion Δz*
to the move Δa is a set of local GPs (:mod:`~handeye_controllers.gpr`), pre-trained on an
exploration set (Algorithm 1) and learning on-line (Algorithm 2): every executed move and
the image motion it caused in the next frame are a new sample. Each new frame:

1. the sample of the last frame, [a, Δz measured] → Δa, goes to the models;
2. the task's goal (the reference fields ``target_index`` k and ``desired_position``
   (x*, y*)) and the ``template`` perceiver's
   target k give the error; Δz* is ``gain`` times it, at most ``max_motion`` long;
3. Δa = Φ(a, Δz*), each chamber's change at most ``max_step``, and a + Δa is brought back
   into the non-redundant set (eq. 15: the lowest chamber at zero) within the valves' range.

The paper's actuation a is the input "at equilibrium", set by stepper-driven syringes that
reach it at once. Pressure-regulated chambers reach a set-point with a lag (80 ms on the
simulated robot, more than a frame), so with ``state = "measured"`` (the default) a is the
chambers' *measured* pressure: a sample pairs the pressure change between two frames with
the image motion between them (both what happened, so consistent with the pre-training
set's rests), and the set-point asks for the wanted change divided by the fraction of a
set-point change the chambers reach within one frame (estimated on-line from the
readings). ``state = "commanded"`` is the paper's literal reading: a is the set-point and
a sample pairs the commanded move with the next frame's motion (docs/controllers.md has
what each does to learning).

The controller targets the ``PressureValve`` and ``Camera`` interfaces and the perceiver's
features only.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from handeye_controllers.gpr.fit import pretrain
from handeye_controllers.gpr.local import Hyperparameters, LocalGPR
from handeye_controllers.gpr.pretraining import load_pretraining
from handeye_controllers.image_servo import (
    GOAL_FIELDS,
    TARGET_FEATURES,
    ImageGoal,
    finite,
    non_redundant,
    wanted_motion,
)
from handeye_hal.arrays import FloatArray
from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError, UsageError
from handeye_hal.signals import Signal
from handeye_hal.types import Command, Observation, Reference, RigDescription
from handeye_hal.units import Pascals

__all__ = ["LocalGPRController"]


class LocalGPRController(Controller):
    """Visual servo of a soft robot by on-line local GP regression (seed 003).

    Parameters
    ----------
    pretrain : str
        The exploration set (``data/explore.npz`` of a ``soft-explore`` run); empty: no
        pre-training, the first moves explore (random, within ``max_step``) until the
        on-line samples found the first model.
    samples : int
        Pre-training samples drawn from it (the paper: 1000; the scarce model: 300).
    clusters : int
        Local models at the start (the paper: 6).
    capacity : int
        Most samples per local model (300).
    threshold : float
        Similarity below which a sample founds a new local model.
    similarity_scale : float
        Widths of the similarity kernel, in the fitted actuation length scales.
    gain : float
        Fraction of the image error asked for per frame.
    max_motion : float
        Longest image motion asked for per frame [px].
    max_step : float
        Largest change of a chamber's pressure per frame [Pa].
    learn : bool
        Learn on-line (Algorithm 2); off: the pre-trained models only.
    state : "measured" or "commanded"
        What the actuation a is: the chambers' measured pressures, or the set-points.
    sample_frames : int
        Frames each on-line sample spans (1: every frame, the paper's steps). One frame's
        move is small against the matcher's noise and the pressure readings' resolution:
        on the ∞ path per-frame samples made the error grow (5.8 → 9.5 px RMS), five-frame
        ones made it shrink (6.1 → 5.7 px).
    anchored : bool
        Subtract the models' prediction for no motion (Φ(a, 0)) from every prediction: the
        inverse map of no motion is no move. The pre-training moves are large (a median of
        59 px), so near Δz* = 0 the blend has a bias of a few pixels' worth of move, which
        a proportional servo settles against as a steady error (docs/controllers.md).
    project : bool
        Keep the non-redundant set (eq. 15).
    fit_points : int
        Samples the hyperparameters are fitted on.
    perceiver : str
        Label of the ``template`` perceiver with targets.
    """

    requires = frozenset({"valves", "camera"})
    needs_reference = GOAL_FIELDS
    conformance = MappingProxyType({
        "joints": 2, "reference": {"target_index": 0.0, "desired_position": (0.0, 0.0)},
        "parameters": {"pretrain": ""},
        "perception": {"scene": {"name": "template", "block": 24, "target_block": 16,
                                 "target_search": 8, "targets": [[20.0, 12.0]],
                                 "min_score": 0.5}}})

    def __init__(self, rig: RigDescription, *, pretrain: str = "", samples: int = 1000,
                 clusters: int = 6, capacity: int = 300, threshold: float = 0.1,
                 similarity_scale: float = 1.0, gain: float = 0.5, max_motion: float = 12.0,
                 max_step: Pascals = 20e3, learn: bool = True,
                 state: Literal["measured", "commanded"] = "measured",
                 sample_frames: int = 5, anchored: bool = True, project: bool = True,
                 fit_points: int = 500, perceiver: str = "scene") -> None:
        super().__init__(rig)
        rig.require_features("local-gpr", perceiver, TARGET_FEATURES, example="template")
        for key, value in (("samples", samples), ("clusters", clusters),
                           ("capacity", capacity), ("gain", gain), ("max_motion", max_motion),
                           ("max_step", max_step), ("fit_points", fit_points)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        if not 0 < threshold < 1:
            raise ConfigError(f"must be in (0, 1), got {threshold}", path="threshold")
        n = rig.n_channels
        self.x, self.y = load_pretraining(pretrain, non_redundant=project) if pretrain \
            else (np.zeros((0, n + 2)), np.zeros((0, n)))
        if self.x.shape[1] != n + 2:
            raise ConfigError(f"the pre-training set drives {self.x.shape[1] - 2} chambers, "
                              f"the rig has {rig.n_channels} valve channels", path="pretrain")
        self.samples, self.clusters, self.capacity = samples, clusters, capacity
        self.threshold, self.similarity_scale = threshold, similarity_scale
        self.gain, self.max_motion, self.max_step = gain, max_motion, max_step
        self.learn, self.project, self.fit_points = learn, project, fit_points
        self.measured = state == "measured"
        self.anchored = anchored
        if sample_frames < 1:
            raise ConfigError(f"must be >= 1, got {sample_frames}", path="sample_frames")
        self.sample_frames = sample_frames
        self.perceiver = perceiver
        self.high = rig.pressure_range[1]
        self.model: LocalGPR | None = None

    def reset(self, rng: np.random.Generator) -> None:
        """The first reset pre-trains on ``samples`` random samples of the set."""
        n = self.rig.n_channels
        if self.model is None and len(self.x):
            chosen = rng.permutation(len(self.x))[:self.samples]
            self.model = pretrain(self.x[chosen], self.y[chosen], rng, n_actuators=n,
                                  clusters=self.clusters, capacity=self.capacity,
                                  threshold=self.threshold, fit_points=self.fit_points,
                                  similarity_scale=self.similarity_scale)
        elif self.model is None:  # nothing to fit on: unit hyperparameters in units of
            # the largest move and motion of a frame
            hyper = Hyperparameters(signal=1.0, noise=0.01, lengths=np.ones(n + 2))
            self.model = LocalGPR((hyper,) * n, np.ones(n), capacity=self.capacity,
                                  threshold=self.threshold,
                                  input_scale=np.r_[np.full(n, self.max_step),
                                                    np.full(2, self.max_motion)],
                                  output_scale=np.full(n, self.max_step))
        self._rng = rng
        self._a: FloatArray | None = None  # the actuation (measured or commanded)
        self._command: FloatArray | None = None  # the last set-points sent
        self._before: FloatArray | None = None  # the actuation when they were sent
        self._window: tuple[FloatArray, FloatArray, int] | None = None
        self._reach = 1.0  # fraction of a set-point change reached within a frame
        self._sequence = -1
        self._out = self._quiet()

    def _quiet(self) -> dict[str, Any]:
        n = len(self.model.models) if self.model else 0
        return {"error": np.full(2, np.nan), "wanted": np.full(2, np.nan),
                "models": float(n), "learned": 0.0,
                "reach": getattr(self, "_reach", 1.0)}

    def step(self, observation: Observation, reference: Reference) -> Command:
        if self.model is None:
            raise UsageError("LocalGPRController: no model yet: call reset() before step()")
        frame = observation.frame
        if frame is None or frame.sequence == self._sequence:
            return Command()  # one decision per frame; the chambers hold meanwhile
        self._sequence = frame.sequence
        features = observation.features[self.perceiver]
        measured = observation.pressures.p if observation.pressures else None
        if self.measured and measured is not None:
            self._a = measured.copy()
            self._observe_reach()
        elif self._a is None:  # start from where the chambers are
            self._a = non_redundant(measured if measured is not None else
                                    np.zeros(self.rig.n_channels), self.high, self.project)
        self._out = self._quiet()
        self._learn(features["motion"])
        goal = ImageGoal.of(reference, features)
        if not finite(goal.position):
            return Command()
        wanted = wanted_motion(goal.error, self.gain, self.max_motion)
        if self.model.models:
            move = self.model.predict(np.r_[self._a, wanted])
            if self.anchored:  # no motion wanted, no move: the map's bias at Δz* = 0
                move = move - self.model.predict(np.r_[self._a, 0.0, 0.0])
        else:  # no model yet: explore
            move = self._rng.uniform(-self.max_step, self.max_step, len(self._a))
        move = np.clip(move, -self.max_step, self.max_step)
        if self.measured:  # the set-point the chambers reach that much of in a frame
            target = non_redundant(self._a + move / self._reach, self.high, self.project)
        else:
            target = non_redundant(self._a + move, self.high, self.project)
        self._before, self._command = self._a, target
        if not self.measured:
            self._a = target
        self._out.update(error=goal.error, wanted=wanted, reach=self._reach)
        return Command(pressures=target)

    def _observe_reach(self) -> None:
        """The fraction of the last set-point change the chambers reached in a frame
        (least squares, smoothed)."""
        if self._before is None or self._command is None or self._a is None:
            return
        asked = self._command - self._before
        if float(asked @ asked) > (0.01 * self.max_step) ** 2:
            observed = float((self._a - self._before) @ asked) / float(asked @ asked)
            self._reach = float(np.clip(0.9 * self._reach + 0.1 * observed, 0.2, 1.0))

    def _learn(self, motion: FloatArray) -> None:
        """Algorithm 2 with the move of the last ``sample_frames`` frames and the image
        motion over them (summed): a window starts afresh after a lost frame."""
        if self.model is None:
            raise UsageError("LocalGPRController: no model yet: call reset() before step()")
        if self._a is None:
            raise UsageError("LocalGPRController: no a yet: call reset() before step()")
        if not self.learn:
            return
        if self._window is None or not finite(motion):
            self._window = (self._a.copy(), np.zeros(2), 0)
            return
        start, summed, frames = self._window
        summed, frames = summed + motion, frames + 1
        self._window = (start, summed, frames)
        if frames < self.sample_frames:
            return
        self._window = (self._a.copy(), np.zeros(2), 0)
        move = self._a - start
        if np.any(move):
            self.model.update(np.r_[start, summed], move)
            self._out.update(learned=1.0, models=float(len(self.model.models)))

    def signals(self) -> tuple[Signal, ...]:
        xy = ("x", "y")
        return (Signal("error", "px", "wanted − current position of the goal's target",
                       (2,), xy),
                Signal("wanted", "px", "image motion asked for in this frame (Δz*)", (2,), xy),
                Signal("models", "1", "local models"),
                Signal("learned", "1", "1 when a sample was learned in this tick"),
                Signal("reach", "1", "fraction of a set-point change the chambers reach "
                       "within a frame (estimated)"))

    def diagnostics(self) -> Mapping[str, Any]:
        return MappingProxyType(self._out)
