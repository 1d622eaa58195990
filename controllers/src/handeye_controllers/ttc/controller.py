"""``time-to-contact``: land an eye-in-hand camera on an object at a given time (thesis 5.5).

Figure 5.13's loop, every control tick: the *interpolator* fits ξ0, ξ1 of the blob's
visual state (:mod:`~handeye_controllers.ttc.criterion`) and reads θ, θ' of joints 1-3;
the *criterionator* gives the next visual set-point from them and the remaining time to
contact; a feed-forward network gives the joint accelerations, sent as acceleration
commands. Learning is by interpolation (5.41): every measured frame gives the sample "from
the visual state and the joints at i, the accelerations applied led to this frame",
on-line, into a memory of the newest samples that the learner trains on (inline, in a
thread or in a process, as in 4.2.4: the network asks the learner for its newest weights
before every forward pass).

What the network sees (``inputs``): eq. 5.39's 20 inputs, or (the default) the frames'
second difference over ξz with the image position and the joints, from which it gives the
mean acceleration of the two ticks around the newest frame; docs/controllers.md
("time-to-contact") derives it and shows why eq. 5.39 as it stands does not learn here.
While only watching, the controller babbles (random accelerations, 5.5.5 step 1.1), so
the network has samples before its first approach; when the object is out of sight during
an approach (it fills the view in the last centimetres), the last acceleration is held.

The task drives it through the reference's fields ``remaining`` (τ, the time left to
contact [s]; NaN while the controller only watches, before and after an approach),
``attempt`` (the repeat of a failed trial, 0 first) and ``trial`` (its index). On a repeat the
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
from handeye_controllers.learning.bank import BANK_LAYOUT, LearnerBank
from handeye_controllers.learning.learner import LEARNERS
from handeye_controllers.learning.memory import FifoMemory
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.storage import expect_controller, load_arrays, save_arrays
from handeye_controllers.ttc.criterion import VisualInterpolator, criterionator, visual_state
from handeye_hal.arrays import FloatArray
from handeye_hal.controller import Controller, LearnedState
from handeye_hal.description import RigDescription
from handeye_hal.errors import ConfigError, UsageError, unobserved
from handeye_hal.signals import Signal
from handeye_hal.types import Command, CommandMode, JointCommand, Observation, Reference

__all__ = ["TimeToContactController", "thesis_noise", "thesis_sigma"]

THESIS_INPUTS = 20
DIFFERENCE_INPUTS = 22
VISUAL_SCALE = np.array([1 / 3, 1 / 3, 30.0])
"""Input scale of ξ0 and ξ0d (x/√A, y/√A, 1/√A): about ±1 over the approaches."""
RATE_SCALE = 10.0 * VISUAL_SCALE
"""Input scale of ξ1 and ξ1d [per tick]."""
IMAGE_SCALE = 1 / 200
"""Input scale of the image position ξx/ξz, ξy/ξz [px]."""
CHANGE_SCALE = np.array([0.3, 0.3, 100.0])
"""Input scale of the second difference over ξz: f·Δ²X/Z [px], Δ²Z/Z [1] per tick²."""
SPEED_SCALE = 5.0
"""Input scale of θ' [rad/s]."""


def thesis_sigma(area: float, level: float) -> FloatArray | None:
    """5.6.1's per-frame standard deviation of ξ (x, y, z) at noise level ``level`` for a
    blob of ``area`` [px^2]: level · (0.010/√A, 0.016/√A, 0.0036·√A/(2A√A)); None at level
    0."""
    if not level > 0:
        return None
    root = math.sqrt(area)
    return level * np.array([0.010 / root, 0.016 / root, 0.0018 / area])


def thesis_noise(xi0: FloatArray, xi1: FloatArray, sigma: FloatArray,
                 rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    """ξ0 and ξ1 (3,) with 5.6.1's noise: σ(ξ0) = 2σ, σ(ξ1) = 7σ (``sigma`` from
    :func:`thesis_sigma`; 2 and 7 are 5.32's spreads of a fit over about six frames)."""
    return (xi0 + 2.0 * sigma * rng.standard_normal(3),
            xi1 + 7.0 * sigma * rng.standard_normal(3))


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
        The approach's order n (2: constant deceleration, lemma 5.2); 0 lets the
        criterionator choose it from the motion (eq. 5.35; measured worse, see
        docs/experiments.md).
    inputs : {"differences", "thesis"}
        What the network sees (docs/controllers.md, "time-to-contact"). ``"thesis"``:
        eq. 5.39's 20 inputs (ξ0, ξ1, ξ0d, ξ1d of three axes, θ2, θ3, θ', θ'') giving
        θ''[i+1], which do not learn on this arm (measured). ``"differences"`` (22): the
        image position ξ/ξz at i, the second difference (ξ[i+1] − 2ξ[i] + ξ[i−1])/ξz of the
        frames (in control: ξ[i+1] the criterionator's set-point), θ2, θ3, θ', and the
        second difference times θ2, θ3 and the image position; it gives the mean of
        θ''[i] and θ''[i+1], which is what the frames' second difference measures.
    babble : float
        Largest random acceleration while only watching [rad/s²], new every tick (0: none).
    perceiver : str
        Label of the blob perceiver.
    input_noise : float
        The thesis's noise study (5.6.1), level l (0: none): normal noise added to the
        interpolated ξ0 and ξ1 of every measured frame, with σ(ξ0) = 2l·σ and σ(ξ1) = 7l·σ
        per axis (the standard deviations a fit over M frames gives, 5.32), σ = 0.010/√A,
        0.016/√A and 0.0018/A for x, y and z (chapter 3's σx = 0.010·√A, σy = 0.016·√A,
        σA = 0.0036·√A px per frame, in ξ's units; A the frame's area [px^2]); with
        ``inputs = "differences"`` each frame's ξ, which the network sees, gets the noise of
        ξ0 too. It reaches the network's inputs, its learning samples and the
        criterionator, as in the thesis ("noise is present in the measurements, and also in
        the learning samples"). Meant for a feature-sensing camera (the thesis's
        condition); a rendering camera has its own noise (plant ``noise``).
    """

    requires = frozenset({"robot", "camera"})
    needs_reference = MappingProxyType({"remaining": "s", "trial": "1", "attempt": "1"})
    conformance = MappingProxyType({"perception": {"object": {"name": "blob"}},
                                    "reference": {"remaining": math.nan, "trial": 0.0,
                                                  "attempt": 0.0}})

    def __init__(self, rig: RigDescription, *, hidden: int = 6, window: int = 5,
                 memory: int = 4000, evaluations_per_round: int = 150,
                 learning: Literal["inline", "thread", "process", "frozen"] = "inline",
                 exploration: float = 0.5, order: float = 2.0,
                 inputs: Literal["differences", "thesis"] = "differences",
                 babble: float = 1.5, perceiver: str = "object",
                 input_noise: float = 0.0) -> None:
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
        for name, amount in (("exploration", exploration), ("order", order),
                             ("babble", babble), ("input_noise", input_noise)):
            if amount < 0:
                raise ConfigError(f"must be >= 0, got {amount}", path=name)
        if learning not in LEARNERS:
            raise ConfigError(f"expected one of {sorted(LEARNERS)}, got {learning!r}",
                              path="learning")
        if inputs not in ("differences", "thesis"):
            raise ConfigError(f"expected 'differences' or 'thesis', got {inputs!r}",
                              path="inputs")
        self.inputs = inputs
        self.n_inputs = DIFFERENCE_INPUTS if inputs == "differences" else THESIS_INPUTS
        self.perceiver = perceiver
        self.network = Network(self.n_inputs, hidden, 3)
        self.window, self.memory_size = window, memory
        self.evaluations = evaluations_per_round
        self.learning, self.exploration = learning, exploration
        self.order = order or None
        self.babble = babble
        self.input_noise = input_noise
        limits = rig.joint_limits
        if limits is None:
            raise ConfigError("the rig describes no joint limits")
        self.max_acceleration = limits.max_acceleration
        self._bank: LearnerBank | None = None

    # -- the loop ---------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator) -> None:
        """Forget the approach; the first reset also draws the initial weights."""
        self._rng = rng
        if self._bank is None:
            memory = FifoMemory(self.n_inputs, 3, capacity=self.memory_size)
            self._bank = LearnerBank(
                self.network, [memory], self.network.initial_weights(rng, scale=0.3),
                learning=self.learning, method="cg", evaluations_per_round=self.evaluations,
                weight_decay=1e-5)
        self._interpolator = VisualInterpolator(self.window)
        self._episode: tuple[float, float] | None = None
        self._tick = 0
        self._previous: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self._last: tuple[int, FloatArray] | None = None  # (tick, raw ξ) of the last frame
        self._held: FloatArray | None = None  # the approach's last acceleration
        self._dq: FloatArray | None = None
        self._order = np.full(3, np.nan)
        self._remaining = math.nan

    @staticmethod
    def _difference_inputs(before: FloatArray, now: FloatArray, after: FloatArray,
                           joints: FloatArray) -> FloatArray:
        """The 22 ``"differences"`` inputs, scaled, from ξ at i−1, i and i+1 (3,) each and
        ``joints`` = (θ (3) [rad], θ' (3) [rad/s], θ'' (3) [rad/s²]) at i: the image
        position (2), the second difference (3), θ2, θ3, θ' (3), and the second
        difference times θ2, θ3 and the image position (12: how much joint acceleration
        a visual change takes varies with the pose, and a product is what a few hidden
        units approximate worst)."""
        over_z = 1.0 / now[2]
        image = now[:2] * over_z * IMAGE_SCALE
        change = (after - 2.0 * now + before) * over_z * CHANGE_SCALE
        return np.r_[image, change, joints[1:3], joints[3:6] * SPEED_SCALE,
                     np.outer(change, np.r_[joints[1:3], image]).ravel()]

    @staticmethod
    def _thesis_inputs(xi0: FloatArray, xi1: FloatArray, xi0d: FloatArray, xi1d: FloatArray,
                       joints: FloatArray) -> FloatArray:
        """Eq. 5.39's 20 inputs, scaled; ``joints`` as in :meth:`_difference_inputs`."""
        return np.r_[xi0 * VISUAL_SCALE, xi1 * RATE_SCALE, xi0d * VISUAL_SCALE,
                     xi1d * RATE_SCALE, joints[1:3], joints[3:6], joints[6:9]]

    def step(self, observation: Observation, reference: Reference) -> Command:
        if observation.joints is None:
            raise unobserved("joint state", "robot")
        bank = self.bank
        remaining_s = float(reference["remaining"])
        attempt, trial = float(reference["attempt"]), float(reference["trial"])
        if self._episode != (attempt, trial):  # a new trial or repeat: a new start
            self._episode = (attempt, trial)
            self._interpolator.clear()
            self._previous, self._last, self._dq, self._held = None, None, None, None
        period = self.rig.control_period
        q, dq = observation.joints.q, observation.joints.dq
        ddq = np.zeros(3) if self._dq is None else (dq - self._dq) / period
        self._dq = dq.copy()
        state = np.r_[q, dq, ddq]
        self._tick += 1
        features = observation.features[self.perceiver]
        seen = Seen.of(features)
        measured = seen.visible and bool(features.get("complete", 1.0)) and seen.area > 0
        clean = visual_state(seen.x, seen.y, seen.area) if measured else None
        sigma = thesis_sigma(seen.area, self.input_noise) if clean is not None else None
        raw = clean
        if sigma is not None and clean is not None and self.inputs == "differences":
            raw = clean + 2.0 * sigma * self._rng.standard_normal(3)
        last = self._last[1] if self._last is not None and \
            self._last[0] == self._tick - 1 else None
        self._last = (self._tick, raw) if raw is not None else None
        if clean is not None:
            self._interpolator.add(self._tick, clean)
        if not self._interpolator.ready:
            self._previous = None
            return Command()
        xi0, xi1 = self._interpolator.estimate(self._tick)
        if sigma is not None:  # 5.6.1: on ξ0 and ξ1, after the fit
            xi0, xi1 = thesis_noise(xi0, xi1, sigma, self._rng)
        self._learn(raw, last, xi0, xi1, state, ddq)
        self._remaining = remaining_s / period
        if not self._remaining >= 1.0:  # only watching (babbling), or contact is due now
            self._order, self._held = np.full(3, np.nan), None
            if math.isnan(remaining_s) and self.babble:
                return self._command(self._rng.uniform(-self.babble, self.babble, 3))
            return Command()
        if raw is None and self._held is not None:  # out of sight: hold the last
            return self._command(self._held)
        xi0d, xi1d, _ = criterionator(xi0, xi1, self._remaining, order=self.order)
        with np.errstate(divide="ignore", invalid="ignore"):
            self._order = -self._remaining * xi1 / xi0
        if self.inputs == "differences":
            now = raw if raw is not None else xi0  # a frame missing: the fit's value
            before = last if last is not None else \
                self._interpolator.estimate(self._tick - 1)[0]
            x = self._difference_inputs(before, now, xi0d, state)
        else:
            x = self._thesis_inputs(xi0, xi1, xi0d, xi1d, state)
        bank.train()  # an inline learner trains here, in the tick
        acceleration = self.network.forward(bank.weights(), x[None, :])[0]
        if attempt > 0 and self.exploration:
            acceleration = acceleration + self._rng.normal(0.0, self.exploration * attempt, 3)
        self._held = acceleration
        return self._command(acceleration)

    def _command(self, acceleration: FloatArray) -> Command:
        if self.max_acceleration is None:
            raise ConfigError("the rig describes no joint acceleration limits")
        clipped = np.clip(acceleration, -self.max_acceleration, self.max_acceleration)
        return Command(joints=JointCommand(CommandMode.ACCELERATION, clipped))

    def _learn(self, raw: FloatArray | None, last: FloatArray | None, xi0: FloatArray,
               xi1: FloatArray, state: FloatArray, ddq: FloatArray) -> None:
        """Eq. 5.41: the sample "from the visual state and the joints at i−1, the
        acceleration applied, ``ddq``, led to this frame's"; and keep this tick's."""
        bank = self.bank
        if raw is not None and self._previous is not None:
            if self.inputs == "differences":
                # the second difference sees the mean acceleration of the two ticks
                # around frame i: the one before it (in before_state) and ddq after it
                before, now, before_state = self._previous
                bank.add(self._difference_inputs(before, now, raw, before_state),
                         0.5 * (before_state[6:9] + ddq))
            else:
                before0, before1, before_state = self._previous
                bank.add(self._thesis_inputs(before0, before1, xi0, xi1, before_state), ddq)
        if self.inputs == "differences":
            self._previous = (last, raw, state) if raw is not None and last is not None \
                else None
        else:
            self._previous = (xi0, xi1, state) if raw is not None else None

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("remaining_ticks", "1", "time to contact left, in ticks (NaN when "
                       "only watching)"),
                Signal("order", "1", "the approach's order n = −τ·ξ1/ξ0 per axis (5.35, "
                       "unrounded)", (3,), ("x", "y", "z")),
                Signal("samples", "1", "samples in the learner's memory"))

    def diagnostics(self) -> dict[str, Any]:
        return {"remaining_ticks": self._remaining, "order": self._order,
                "samples": float(len(self.bank.driving.memory))}

    @property
    def bank(self) -> LearnerBank:
        """The controller's learners (made by the first :meth:`reset`)."""
        if self._bank is None:
            raise UsageError("TimeToContactController: no learner yet: call reset() before step()")
        return self._bank

    # -- learned state ----------------------------------------------------------------------
    def save_learned(self, directory: Path) -> None:
        """Weights and samples (``state.json``/``.npz``, the learner bank's keys)."""
        save_arrays(Path(directory), {"controller": "time-to-contact", "layout": BANK_LAYOUT,
                                      "hidden": self.network.n_hidden},
                    self.bank.arrays())

    def load_learned(self, directory: Path) -> None:
        """Start from a saved state (its weights and its newest samples). A state saved
        before the learner bank (arrays ``weights``, ``x``, ``y``) loads too."""
        bank = self.bank
        description, arrays = load_arrays(Path(directory))
        expect_controller(description, "time-to-contact", self.network.n_hidden, directory)
        if "layout" not in description:  # the one learner's arrays, unprefixed
            arrays = {f"l0.{key}": value for key, value in arrays.items()}
        bank.restore(bank.read_state(arrays, f"learned state in {str(directory)!r}"))

    def close(self) -> None:
        if self._bank is not None:
            self._bank.close()
