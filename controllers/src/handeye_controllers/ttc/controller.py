"""``time-to-contact``: land an eye-in-hand camera on an object at a given time (thesis 5.5).

Figure 5.13's loop, every control tick: the *interpolator* fits ξ0, ξ1 of the blob's
visual state (:mod:`~handeye_controllers.ttc.criterion`) and reads θ, θ', θ'' of joints 1-3
(θ'' from the change of the measured θ'); the *criterionator* gives the next visual
set-point (ξ0d, ξ1d) from them and the remaining time to contact; a feed-forward network
(20 inputs, eq. 5.39: ξ0, ξ1, ξ0d, ξ1d of the three axes, θ2, θ3, θ', θ'') gives the joint
accelerations θ''[i+1], sent as acceleration commands. Learning is by interpolation (5.41):
every tick whose frame was measured gives the sample "from ξ[i−1] and the state at i−1,
the acceleration that was applied led to ξ[i]", on-line, into a memory of the newest
samples that the learner trains on (inline, in a thread or in a process, as in 4.2.4: the
network asks the learner for its newest weights before every forward pass).

The task drives it through the reference: ``target = [τ, attempt, trial]`` with τ the time
left to contact [s] (NaN while the controller only watches, before and after an approach),
``attempt`` the repeat of a failed trial (0 first), ``trial`` its index. On a repeat the
network's output gets additive white noise of ``exploration``·attempt [rad/s²] (5.5.6).
The controller sees no plant: only the robot's joints and the perception stage's blob.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from handeye_controllers.camera_input import BLOB_FEATURES, Seen
from handeye_controllers.learning.learner import LEARNERS, Learner
from handeye_controllers.learning.memory import FifoMemory
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.storage import expect, load_arrays, save_arrays
from handeye_controllers.ttc.criterion import VisualInterpolator, criterionator, visual_state
from handeye_hal.arrays import FloatArray
from handeye_hal.controller import Controller, LearnedState
from handeye_hal.description import RigDescription
from handeye_hal.errors import ConfigError
from handeye_hal.signals import Signal
from handeye_hal.types import Command, CommandMode, JointCommand, Observation, Reference

__all__ = ["TimeToContactController"]

INPUTS = 20
VISUAL_SCALE = np.array([1 / 3, 1 / 3, 30.0])
"""Input scale of ξ0 and ξ0d (x/√A, y/√A, 1/√A): about ±1 over the approaches."""
RATE_SCALE = 10.0 * VISUAL_SCALE
"""Input scale of ξ1 and ξ1d [per tick]."""
STEP_SCALE = 100.0 * VISUAL_SCALE
"""Input scale of the set-point's increments ξ0d − ξ0 − ξ1 and ξ1d − ξ1 [per tick²]."""
RATIO_SCALE = np.array([1 / 200, 1 / 200, 1.0])
"""Input scale of ξ0/ξ0z: the image position [px] (and 1)."""
RATIO_RATE = np.array([1 / 7, 1 / 7, 40.0])
"""Input scale of ξ1/ξ0z: the image velocity [px/tick] and ḋz/dz [1/tick]."""
RATIO_STEP = np.array([0.5, 0.5, 130.0])
"""Input scale of the set-point's increments over ξ0z [px/tick², 1/tick²]."""


class TimeToContactController(Controller, LearnedState):
    """The time-to-contact controller.

    Parameters
    ----------
    hidden : int
        Hidden units (thesis: 6, from the AMEF sizing of 5.5.7).
    window : int
        Ticks the interpolator fits ξ over (≥ 3).
    memory : int
        Newest samples the learner keeps.
    evaluations_per_round : int
        CG error evaluations per training round.
    learning : {"inline", "thread", "process", "frozen"}
    exploration : float
        Noise on a repeated trial's accelerations, per repeat [rad/s²].
    order : float
        0: the criterionator chooses the approach's order (eq. 5.35); otherwise that
        fixed n (2 is lemma 5.2).
    acceleration_input : bool
        Give the network θ'' (eq. 5.39); without it the inputs θ'' are zero (measured:
        with it the learned accelerations alternate in sign from tick to tick).
    inputs : {"thesis", "increments", "ratios"}
        The 12 visual inputs: eq. 5.39's ξ0, ξ1, ξ0d, ξ1d; or the set-point as its
        increments over the current state (ξ0d − ξ0 − ξ1, ξ1d − ξ1: the small per-tick
        change no longer a difference of two large inputs); or those over ξ0z = 1/√A
        (scale-free: ξ0/ξ0z is the image position, ξ1z/ξ0z = ḋz/dz, so the object's
        unknown size drops out and the network recovers metres from the arm's pose).
    perceiver : str
        Label of the blob perceiver.
    """

    requires = frozenset({"robot", "camera"})
    conformance = MappingProxyType({"perception": {"object": {"name": "blob"}}})

    def __init__(self, rig: RigDescription, *, hidden: int = 6, window: int = 5,
                 memory: int = 2000, evaluations_per_round: int = 20,
                 learning: Literal["inline", "thread", "process", "frozen"] = "inline",
                 exploration: float = 0.5, order: float = 0.0,
                 acceleration_input: bool = True,
                 inputs: Literal["thesis", "increments", "ratios"] = "thesis",
                 perceiver: str = "object") -> None:
        super().__init__(rig)
        rig.require_features("time-to-contact", perceiver, BLOB_FEATURES)
        if CommandMode.ACCELERATION not in rig.command_modes:
            raise ConfigError("needs a robot that takes joint accelerations "
                              "(command mode 'acceleration'), e.g. plant 'oscar'")
        if rig.n_joints != 3:
            raise ConfigError(f"drives joints 1-3; the rig has {rig.n_joints} joints")
        for key, value in (("hidden", hidden), ("memory", memory),
                           ("evaluations_per_round", evaluations_per_round)):
            if value < 1:
                raise ConfigError(f"must be >= 1, got {value}", path=key)
        if window < 3:
            raise ConfigError(f"must be >= 3 ticks (a quadratic), got {window}", path="window")
        if exploration < 0 or order < 0:
            raise ConfigError("exploration and order must be >= 0")
        if learning not in LEARNERS:
            raise ConfigError(f"expected one of {sorted(LEARNERS)}, got {learning!r}",
                              path="learning")
        self.perceiver = perceiver
        self.network = Network(INPUTS, hidden, 3)
        self.window, self.memory_size = window, memory
        self.evaluations = evaluations_per_round
        self.learning, self.exploration = learning, exploration
        self.order = order or None
        self.acceleration_input = acceleration_input
        if inputs not in ("thesis", "increments", "ratios"):
            raise ConfigError(f"expected 'thesis', 'increments' or 'ratios', got {inputs!r}",
                              path="inputs")
        self.inputs = inputs
        limits = rig.joint_limits
        assert limits is not None
        self.max_acceleration = limits.max_acceleration
        self._learner: Learner | None = None

    # -- the loop ---------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator) -> None:
        """Forget the approach; the first reset also draws the initial weights."""
        self._rng = rng
        if self._learner is None:
            memory = FifoMemory(INPUTS, 3, capacity=self.memory_size)
            self._learner = LEARNERS[self.learning](
                self.network, memory, self.network.initial_weights(rng, scale=0.3),
                method="cg", evaluations_per_round=self.evaluations, weight_decay=1e-5)
        self._interpolator = VisualInterpolator(self.window)
        self._episode: tuple[float, float] | None = None
        self._tick = 0
        self._previous: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self._dq: FloatArray | None = None
        self._order = np.full(3, np.nan)
        self._remaining = math.nan

    def _inputs(self, xi0: FloatArray, xi1: FloatArray, xi0d: FloatArray, xi1d: FloatArray,
                joints: FloatArray) -> FloatArray:
        """Eq. 5.39's 20 inputs, scaled; ``joints`` = (θ (3), θ' (3) [rad/s], θ'' (3))."""
        if self.inputs == "ratios":  # scale-free: over ξ0z = 1/√A, the object's size drops
            scale = 1.0 / xi0[2]
            visual = np.r_[xi0 * scale * RATIO_SCALE, xi1 * scale * RATIO_RATE,
                           (xi0d - xi0 - xi1) * scale * RATIO_STEP,
                           (xi1d - xi1) * scale * RATIO_STEP]
        elif self.inputs == "increments":  # the set-point as its increments
            visual = np.r_[xi0 * VISUAL_SCALE, xi1 * RATE_SCALE,
                           (xi0d - xi0 - xi1) * STEP_SCALE, (xi1d - xi1) * STEP_SCALE]
        else:  # eq. 5.39 as it stands
            visual = np.r_[xi0 * VISUAL_SCALE, xi1 * RATE_SCALE, xi0d * VISUAL_SCALE,
                           xi1d * RATE_SCALE]
        return np.r_[visual, joints[1:3], joints[3:6],
                     joints[6:9] if self.acceleration_input else np.zeros(3)]

    def step(self, observation: Observation, reference: Reference) -> Command:
        assert observation.joints is not None and self._learner is not None
        target = reference.target if reference.target is not None else np.full(3, np.nan)
        remaining_s, attempt, trial = (float(v) for v in np.r_[target, np.nan, np.nan][:3])
        if self._episode != (attempt, trial):  # a new trial or repeat: a new start
            self._episode = (attempt, trial)
            self._interpolator.clear()
            self._previous, self._dq = None, None
        period = self.rig.control_period
        q, dq = observation.joints.q, observation.joints.dq
        ddq = np.zeros(3) if self._dq is None else (dq - self._dq) / period
        self._dq = dq.copy()
        state = np.r_[q, dq, ddq]
        self._tick += 1
        features = observation.features[self.perceiver]
        seen = Seen.of(features)
        measured = seen.visible and bool(features.get("complete", 1.0)) and seen.area > 0
        if measured:
            self._interpolator.add(self._tick, visual_state(seen.x, seen.y, seen.area))
        if not self._interpolator.ready:
            self._previous = None
            return Command()
        xi0, xi1 = self._interpolator.estimate(self._tick)
        if measured and self._previous is not None:  # 5.41: what the last acceleration did
            before0, before1, before_state = self._previous
            self._learner.add(self._inputs(before0, before1, xi0, xi1, before_state), ddq)
        self._previous = (xi0, xi1, state) if measured else None
        self._remaining = remaining_s / period
        if not self._remaining >= 1.0:  # only watching, or contact is due now
            self._order = np.full(3, np.nan)
            return Command()
        xi0d, xi1d, _ = criterionator(xi0, xi1, self._remaining, order=self.order)
        with np.errstate(divide="ignore", invalid="ignore"):
            self._order = -self._remaining * xi1 / xi0
        x = self._inputs(xi0, xi1, xi0d, xi1d, state)
        acceleration = self.network.forward(self._learner.weights(), x[None, :])[0]
        if attempt > 0 and self.exploration:
            acceleration = acceleration + self._rng.normal(0.0, self.exploration * attempt, 3)
        assert self.max_acceleration is not None
        acceleration = np.clip(acceleration, -self.max_acceleration, self.max_acceleration)
        return Command(joints=JointCommand(CommandMode.ACCELERATION, acceleration))

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("remaining_ticks", "1", "time to contact left, in ticks (NaN when "
                       "only watching)"),
                Signal("order", "1", "the approach's order n = −τ·ξ1/ξ0 per axis (5.35, "
                       "unrounded)", (3,), ("x", "y", "z")),
                Signal("samples", "1", "samples in the learner's memory"))

    def diagnostics(self) -> dict[str, Any]:
        assert self._learner is not None
        return {"remaining_ticks": self._remaining, "order": self._order,
                "samples": float(len(self._learner.memory))}

    # -- learned state ----------------------------------------------------------------------
    def save_learned(self, directory: Path) -> None:
        """Weights and samples (``state.json``/``.npz``)."""
        assert self._learner is not None
        x, y = self._learner.memory.arrays()
        save_arrays(Path(directory), {"controller": "time-to-contact",
                                      "hidden": self.network.n_hidden},
                    {"weights": self._learner.published, "x": x, "y": y})

    def load_learned(self, directory: Path) -> None:
        """Start from a saved state (its weights and its newest samples)."""
        assert self._learner is not None
        description, arrays = load_arrays(Path(directory))
        if description.get("controller") != "time-to-contact" or \
                description.get("hidden") != self.network.n_hidden:
            raise ConfigError(f"learned state in {directory} is of controller "
                              f"{description.get('controller')!r} with hidden = "
                              f"{description.get('hidden')!r}; expected 'time-to-contact' "
                              f"with hidden = {self.network.n_hidden}")
        where = f"learned state in {str(directory)!r}"
        weights = expect(arrays, "weights", (self.network.n_weights,), where)
        x = expect(arrays, "x", (None, INPUTS), where)
        y = expect(arrays, "y", (len(x), 3), where)
        self._learner.set_weights(weights)
        for xi, yi in zip(x, y, strict=True):
            self._learner.add(xi, yi)

    def close(self) -> None:
        if self._learner is not None:
            self._learner.close()
