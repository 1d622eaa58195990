"""The learning eye-in-hand positioning controller of thesis chapter 4.

A network ``(x, y, A, θ2, θ3) → (Δθ1, Δθ2, Δθ3)`` with 27 hidden units moves the camera
in the hand over the object: the goal ξd = (x_d, y_d, A_d), the reference fields
``goal_position`` (x_d, y_d) and ``goal_area`` A_d, is the object's image position [px
from the image centre] and area [px^2] seen from the grasping position (the lens's
optical-centre offset puts it some 50 px off the image centre). The network sees the
image error ``(x − x_d, y − y_d, A/A_d − 1)``. Whenever the arm stands still and a new
frame has arrived, the blob features of the perception stage (a ``blob`` perceiver, label
``perceiver``) are read and the network's joint rotation is sent as an interruptible
set-point.

Learning samples come from the moves themselves by *input adjustment* (eq. 4.3): a move
Δθ took the observation ξ[i] to ξ[i+1]; had the object been at
``ξ[i] − R·(ξ[i+1] − ξd)`` (R: the image rotation of the move, from Δθ1), the same Δθ would
have reached the goal, so ``(ξ[i] − R(ξ[i+1] − ξd) − ξd, θ2[i], θ3[i]) → Δθ`` is a sample of
the ideal controller (in image errors: ``e[i] − R·e[i+1]``). Every pair of rests i < j of
one approach gives such a sample (thesis 4.2.2), not only consecutive ones. Samples of
moves that ended close to the goal are "perfect" (quality 0) and replace "imperfect" ones
(quality 1) in a hypercube of bins spanning ±1 in the normalised image error and the
joint ranges of θ2 and θ3. Null-samples ``(0, 0, 0, θ2, θ3) → 0`` (no image error, no
move; when enabled) initialise the hypercube, one in each (θ2, θ3) bin, as in thesis
figure 4.9, and are added again at every reached goal.
Learners of different granularity can run side by side; the one that fits the newest
samples best drives.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import MappingProxyType
from typing import Literal

import numpy as np

from handeye_controllers.camera_input import BLOB_FEATURES, FrameAfterRest, Seen
from handeye_controllers.learning.bank import BANK_LAYOUT, LearnerBank
from handeye_controllers.learning.memory import HypercubeBins
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.storage import expect_controller, load_arrays, save_arrays
from handeye_hal.arrays import FloatArray
from handeye_hal.controller import Controller, LearnedState
from handeye_hal.errors import ConfigError, UsageError, unobserved
from handeye_hal.signals import Signal
from handeye_hal.types import (
    Command,
    CommandMode,
    JointCommand,
    Observation,
    Reference,
    RigDescription,
)
from handeye_hal.units import Radians

__all__ = ["EyeInHandController", "rotate"]

STEP_SCALE = 0.5
"""Network outputs are Δθ / STEP_SCALE [rad]."""
GOAL_FIELDS = MappingProxyType({"goal_position": "px", "goal_area": "px^2"})
"""The reference fields of the goal ξd, with their units (``needs_reference``)."""
SAME_MOVE = 0.02
"""A move counts as the one commanded when every joint ended within this of its
set-point [rad] (positioning errors are a fraction of it)."""


def rotate(xy: FloatArray, angle: float) -> FloatArray:
    """Rotate image coordinates (x, y) by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]])


class EyeInHandController(Controller, LearnedState):
    """Eye-in-hand positioning (thesis chapter 4).

    Parameters
    ----------
    hidden : int
        Hidden units (27 in the thesis).
    granularity : tuple of int
        Bins per input dimension, one learner per entry.
    null_samples : bool
        Initialise the bins with ``(0, 0, 0, θ2, θ3) → 0`` and add one whenever the goal is
        reached.
    tolerance : float
        The goal is reached when |x| and |y| are below this [px] ...
    area_tolerance : float
        ... and |A − A_d|/A_d below this [1].
    perfect : float
        A move is "perfect" when it ended within this many times the tolerance.
    combine_moves : bool
        Learn from every pair of rests of one approach, not only from consecutive ones
        (thesis 4.2.2: n rests make n(n−1)/2 forward samples; θ[0] → θ[2] is a move too).
        The combined moves end where the approach ended, near the goal, so they are the
        "perfect" samples of large errors.
    max_age : int
        Forget a sample once this many newer ones have been offered to its learner (0:
        never). The thesis's remedy for a changed plant (4.2.3: "time-stamping samples such
        that too old samples are always replaced"): otherwise old perfect samples outlive
        any number of new imperfect ones. The seeded null-samples age out too.
    evaluations_per_sample : int
        Training evaluations after each new sample.
    learning : "inline", "thread", "process" or "frozen"
        Where the learners train: in the tick (deterministic), in a thread, in a process
        of their own (real-time runs), or not at all (a learned state, unchanged).
    exploration : float
        Standard deviation of random joint rotations added while few samples exist [rad];
        fades as exp(−samples/exploration_samples).
    exploration_samples : float
        Samples over which exploration fades [1].
    max_step : float
        Largest joint rotation per move [rad].
    perceiver : str
        Label of the blob perceiver whose features the controller reads.
    """

    requires = frozenset({"robot", "camera"})
    needs_reference = GOAL_FIELDS
    conformance = MappingProxyType({
        "perception": {"object": {"name": "blob"}},
        "reference": {"goal_position": (0.0, 0.0), "goal_area": 10000.0}})

    def __init__(self, rig: RigDescription, *, hidden: int = 27,
                 granularity: tuple[int, ...] = (24,), null_samples: bool = True,
                 tolerance: float = 8.0, area_tolerance: float = 0.05, perfect: float = 2.0,
                 combine_moves: bool = True, max_age: int = 0,
                 evaluations_per_sample: int = 100,
                 learning: Literal["inline", "thread", "process", "frozen"] = "inline",
                 exploration: Radians = 0.06, exploration_samples: float = 400.0,
                 max_step: Radians = 1.0, perceiver: str = "object") -> None:
        super().__init__(rig)
        rig.require_features("eye-in-hand", perceiver, BLOB_FEATURES)
        self.perceiver = perceiver
        if CommandMode.POSITION not in rig.command_modes:
            raise ConfigError("needs a robot that takes position set-points")
        if rig.n_joints < 3:
            raise ConfigError(f"needs three joints (θ1, θ2, θ3), the rig has {rig.n_joints}")
        if not granularity or min(granularity) < 1:
            raise ConfigError("expected bin counts >= 1", path="granularity")
        for key, value in (("tolerance", tolerance), ("area_tolerance", area_tolerance),
                           ("max_step", max_step), ("hidden", hidden)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        limits = rig.joint_limits
        if limits is None or not np.all(np.isfinite(np.r_[limits.lower[1:3],
                                                          limits.upper[1:3]])):
            raise ConfigError("needs finite joint limits on θ2 and θ3: they size the bins")
        if rig.camera is None:
            raise ConfigError("the rig describes no camera")
        self.half_size = np.array([rig.camera.width / 2, rig.camera.height / 2])
        self.network = Network(5, hidden, 3)
        self.granularity = tuple(granularity)
        self.null_samples = null_samples
        self.tolerance = tolerance
        self.area_tolerance = area_tolerance
        self.perfect = perfect
        self.combine_moves = combine_moves
        if max_age < 0:
            raise ConfigError(f"must be >= 0 (0: never forget), got {max_age}", path="max_age")
        self.max_age = max_age
        self.evaluations = evaluations_per_sample
        self.learning = learning
        self.exploration = exploration
        self.exploration_samples = exploration_samples
        self.max_step = max_step
        self._bank: LearnerBank | None = None
        self._moves = 0

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the approach; the first reset also draws the initial weights."""
        self._rng = rng
        if self._bank is None:
            # the bins span the inputs' expected values (thesis 4.2.2): ±1 for the image
            # error, the joint ranges for θ2 and θ3
            limits = self.rig.joint_limits
            if limits is None:
                raise ConfigError("the rig describes no joint limits")
            low = [-1.0, -1.0, -1.0, limits.lower[1], limits.lower[2]]
            high = [1.0, 1.0, 1.0, limits.upper[1], limits.upper[2]]
            memories = [HypercubeBins(low, high, cells, n_outputs=3, replace="better",
                                      max_age=self.max_age) for cells in self.granularity]
            self._bank = LearnerBank(self.network, memories,
                                     self.network.initial_weights(rng, scale=0.3),
                                     learning=self.learning, method="cg",
                                     evaluations_per_round=self.evaluations)
            if self.null_samples:
                self._seed_null_samples()
        self._pending: FloatArray | None = None  # the last move's set-point
        # (θ, ξ) at each rest of the current approach, joined by the controller's own moves
        self._chain: list[tuple[FloatArray, Seen]] = []
        self._frames = FrameAfterRest()
        self._moves = 0

    @staticmethod
    def _error(blob: Seen, goal: FloatArray) -> FloatArray:
        """Image error (3,): x, y [px] and area [1] against the goal ξd."""
        return np.array([blob.x - goal[0], blob.y - goal[1], blob.area / goal[2] - 1.0])

    def _inputs(self, error: FloatArray, theta: FloatArray) -> FloatArray:
        return np.array([error[0] / self.half_size[0], error[1] / self.half_size[1],
                         error[2], theta[1], theta[2]])

    def _reached(self, blob: Seen, goal: FloatArray, factor: float = 1.0) -> bool:
        if not blob.visible:
            return False
        error = self._error(blob, goal)
        return bool(abs(error[0]) < factor * self.tolerance
                    and abs(error[1]) < factor * self.tolerance
                    and abs(error[2]) < factor * self.area_tolerance)

    def step(self, observation: Observation, reference: Reference) -> Command:
        if observation.joints is None:
            raise unobserved("joint state", "robot")
        if observation.frame is None:
            raise unobserved("camera frame", "camera")
        frame, joints = observation.frame, observation.joints
        goal = np.r_[reference["goal_position"], reference["goal_area"]]
        if not self._frames.take(joints, frame):  # act on frames exposed at rest only
            return Command()
        theta = joints.q
        blob = Seen.of(observation.features[self.perceiver])
        # Ended where it was sent (within the robot's positioning error)? Otherwise the arm
        # was moved by something else (a new start) and the moves before teach nothing.
        continued = self._pending is not None and bool(
            np.all(np.abs(theta - self._pending) < SAME_MOVE))
        self._pending = None
        if not continued:
            self._chain = []
        if not blob.visible:
            self._chain = []
            return Command()
        if self.combine_moves:
            for before in self._chain:  # every earlier rest of this approach to here
                self._learn(*before, theta, blob, goal)
        elif self._chain:
            self._learn(*self._chain[-1], theta, blob, goal)
        self._chain.append((theta.copy(), blob))
        if self._reached(blob, goal):
            if self.null_samples:
                self._add(np.array([0.0, 0.0, 0.0, theta[1], theta[2]]), np.zeros(3), 0.0)
            return Command()
        bank = self.bank
        learner = bank.select()
        x = self._inputs(self._error(blob, goal), theta)
        bank.train()  # an inline learner trains here, in the tick
        delta = self.network.forward(bank.weights(), x[None, :])[0] * STEP_SCALE
        samples = len(learner.memory)
        if self.exploration:
            fade = math.exp(-samples / self.exploration_samples)
            delta = delta + self._rng.normal(0, self.exploration * fade, 3)
        delta = np.clip(delta, -self.max_step, self.max_step)
        limits = self.rig.joint_limits
        if limits is None:
            raise ConfigError("the rig describes no joint limits")
        target = np.clip(theta + delta, limits.lower, limits.upper)
        self._pending = target
        self._moves += 1
        return Command(joints=JointCommand(CommandMode.POSITION, target))

    def _learn(self, theta_before: FloatArray, before: Seen, theta_after: FloatArray,
               after: Seen, goal: FloatArray) -> None:
        """Input adjustment (4.3): the move's sample of the ideal controller."""
        moved = theta_after - theta_before
        remaining = self._error(after, goal)
        # the error left, expressed in image i: the image turned with joint 1 by Δθ1
        remaining[:2] = rotate(remaining[:2], -moved[0])
        adjusted = self._error(before, goal) - remaining
        quality = 0.0 if self._reached(after, goal, self.perfect) else 1.0
        self._add(self._inputs(adjusted, theta_before), moved / STEP_SCALE, quality)

    def _seed_null_samples(self) -> None:
        """One null-sample at the centre of every (θ2, θ3) bin (the bins span the joints)."""
        bank = self.bank
        for learner in bank.learners:
            memory = learner.memory
            if not isinstance(memory, HypercubeBins):
                raise UsageError("null-samples are seeded into hypercube bins only")
            axes = []
            for k in (3, 4):  # the bins of θ2 and θ3
                cells = memory.granularity[k]
                width = (memory.high[k] - memory.low[k]) / cells
                axes.append(memory.low[k] + width * (np.arange(cells) + 0.5))
            for theta2 in axes[0]:
                for theta3 in axes[1]:
                    learner.add(np.array([0.0, 0.0, 0.0, theta2, theta3]), np.zeros(3), 0.0)

    def _add(self, x: FloatArray, y: FloatArray, quality: float) -> None:
        self.bank.add(x, y, quality)

    @property
    def bank(self) -> LearnerBank:
        """The controller's learners (made by the first :meth:`reset`)."""
        if self._bank is None:
            raise UsageError("EyeInHandController: no learners yet: call reset() before step()")
        return self._bank

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("moves", "1", "moves sent so far"),
                Signal("samples", "1", "samples in the first learner's bins"))

    def diagnostics(self) -> dict[str, float]:
        return {"moves": float(self._moves),
                "samples": float(len(self.bank.learners[0].memory))}

    # -- learned state ----------------------------------------------------------------------
    def save_learned(self, directory: Path) -> None:
        """Weights, samples and their qualities of every learner (``state.json``/``.npz``)."""
        save_arrays(Path(directory), {
            "controller": "eye-in-hand", "layout": BANK_LAYOUT, "hidden": self.network.n_hidden,
            "granularity": list(self.granularity), "null_samples": self.null_samples},
            self.bank.arrays())

    def load_learned(self, directory: Path) -> None:
        """Start from a saved state, also with other bins.

        With as many learners as were saved, learner k gets saved learner k's weights and
        samples; a state of one learner seeds every learner. Samples are offered to the
        bins again, so a coarser hypercube keeps one per cell (perfect ones first): the
        thesis's relearning with "a hypercube of reduced size" after 800 goals. States
        saved before the learner bank have the same arrays and load as they are.
        """
        description, arrays = load_arrays(Path(directory))
        expect_controller(description, "eye-in-hand", self.network.n_hidden, directory)
        bank = self.bank
        bank.restore(bank.read_state(arrays, f"learned state in {str(directory)!r}"))

    def close(self) -> None:
        if self._bank is not None:
            self._bank.close()
