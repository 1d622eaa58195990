"""The ICANN-91 controller: 2-D eye-in-hand positioning learned in a few moves.

van der Smagt & Kröse, *A real-time learning neural robot controller* (ICANN-91): the hand
moves at a constant height (the robot keeps it; only θ1 and θ3 are controlled). A network
``(x, y, θ3) → (Δθ1, Δθ3)`` with 10 sigmoid hidden units, trained by conjugate gradient on
a 100-sample short-term memory, drives the camera over the object. Every camera frame is
a cycle: the newest sample is made from the previous cycle (input adjustment,
``x − T·x'`` with T the image rotation by Δθ1), the network gives a new set-point — sent
while the arm may still be moving — and one learning round is made. Four seed moves
start the memory. Its learned state (weights and the memory's samples) is saved and
loaded like every learning controller's (the learner bank's keys).
"""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

import numpy as np

from handeye_controllers.camera_input import BLOB_FEATURES, Seen
from handeye_controllers.eye_in_hand import rotate
from handeye_controllers.learning.bank import BANK_LAYOUT, LearnerBank
from handeye_controllers.learning.memory import FifoMemory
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
from handeye_hal.units import Radians, Seconds

__all__ = ["EyeInHand2DController"]

STEP_SCALE = 0.2
"""Network outputs are Δθ / STEP_SCALE [rad]."""


class EyeInHand2DController(Controller, LearnedState):
    """ICANN-91 eye-in-hand controller for a robot exposing (θ1, θ3) at constant height.

    Parameters
    ----------
    hidden : int
        Hidden units (10 in the paper).
    memory : int
        Short-term memory size (100).
    seed_step : float
        Size of the four seed moves (±θ1, ±θ3) [rad].
    evaluations_per_cycle : int
        Conjugate-gradient evaluations of the learning round in each cycle.
    camera_unit : float
        One camera unit [px] (the paper's 16×16 image: 512/16 = 32 px).
    tolerance : float
        The goal is reached within this many camera units (0.5).
    cycle_time : float
        Shortest time between cycles [s]: the paper's cycle lasted one learning iteration
        and a part of a move (moves took up to 0.5 s), not one video frame.
    perceiver : str
        Label of the blob perceiver whose features the controller reads.
    """

    requires = frozenset({"robot", "camera"})
    conformance = MappingProxyType({"joints": 2, "perception": {"object": {"name": "blob"}}})

    def __init__(self, rig: RigDescription, *, hidden: int = 10, memory: int = 100,
                 seed_step: Radians = 0.05, evaluations_per_cycle: int = 40,
                 camera_unit: float = 32.0, tolerance: float = 0.5,
                 cycle_time: Seconds = 0.4, perceiver: str = "object") -> None:
        super().__init__(rig)
        rig.require_features("eye-in-hand-2d", perceiver, BLOB_FEATURES)
        self.perceiver = perceiver
        if rig.n_joints != 2 or CommandMode.POSITION not in rig.command_modes:
            raise ConfigError("needs a robot with two position-controlled joints (θ1, θ3), "
                              "e.g. plant 'oscar' with altitude set")
        for key, value in (("hidden", hidden), ("memory", memory), ("seed_step", seed_step),
                           ("camera_unit", camera_unit), ("tolerance", tolerance)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        if rig.camera is None:
            raise ConfigError("the rig describes no camera")
        self.half = np.array([rig.camera.width / 2, rig.camera.height / 2])
        self.network = Network(3, hidden, 2)
        self.memory_size = memory
        self.seed_step = seed_step
        self.evaluations = evaluations_per_cycle
        self.reach_px = tolerance * camera_unit
        self.cycle_time = cycle_time
        self._bank: LearnerBank | None = None
        self._moves = 0

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the trial; the first reset also draws the initial weights."""
        if self._bank is None:  # trained in the cycle, as in the paper
            self._bank = LearnerBank(self.network, [FifoMemory(3, 2, self.memory_size)],
                                     self.network.initial_weights(rng, 0.3), learning="inline",
                                     evaluations_per_round=self.evaluations, min_samples=2)
        s = self.seed_step
        self._seeds = [np.array(m) for m in ((s, 0.0), (-s, 0.0), (0.0, s), (0.0, -s))]
        self._previous: tuple[FloatArray, Seen] | None = None
        self._sequence = -1
        self._last_cycle = -np.inf
        self._moves = 0

    def _inputs(self, blob: Seen, theta: FloatArray) -> FloatArray:
        return np.array([blob.x / self.half[0], blob.y / self.half[1], theta[1]])

    def step(self, observation: Observation, reference: Reference) -> Command:
        if observation.joints is None:
            raise unobserved("joint state", "robot")
        if observation.frame is None:
            raise unobserved("camera frame", "camera")
        bank = self.bank
        frame = observation.frame
        if frame.sequence == self._sequence or frame.t < self._last_cycle + self.cycle_time:
            return Command()
        self._sequence = frame.sequence
        self._last_cycle = frame.t
        theta = observation.joints.q
        blob = Seen.of(observation.features[self.perceiver])
        if not blob.visible:
            self._previous = None
            return Command()
        if self._previous is not None:  # the sample of the last cycle (input adjustment)
            before, seen = self._previous
            moved = theta - before
            if np.any(moved != 0):
                offset = rotate(np.array([blob.x, blob.y]), -moved[0])
                adjusted = Seen(True, seen.x - offset[0], seen.y - offset[1], seen.area)
                bank.add(self._inputs(adjusted, before), moved / STEP_SCALE)
        self._previous = (theta.copy(), blob)
        if abs(blob.x) < self.reach_px and abs(blob.y) < self.reach_px:
            return Command()
        if self._seeds:
            delta = self._seeds.pop(0)
        else:
            bank.train()  # one learning round in the cycle
            delta = self.network.forward(bank.weights(),
                                         self._inputs(blob, theta)[None, :])[0] * STEP_SCALE
        limits = self.rig.joint_limits
        if limits is None:
            raise ConfigError("the rig describes no joint limits")
        self._moves += 1
        target = np.clip(theta + np.clip(delta, -0.3, 0.3), limits.lower, limits.upper)
        return Command(joints=JointCommand(CommandMode.POSITION, target))

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("moves", "1", "set-points sent so far"),)

    def diagnostics(self) -> dict[str, float]:
        return {"moves": float(self._moves)}

    @property
    def bank(self) -> LearnerBank:
        """The controller's learners (made by the first :meth:`reset`)."""
        if self._bank is None:
            raise UsageError("EyeInHand2DController: no learner yet: call reset() before step()")
        return self._bank

    # -- learned state ----------------------------------------------------------------------
    def save_learned(self, directory: Path) -> None:
        """Weights and the short-term memory's samples (``state.json``/``.npz``)."""
        save_arrays(Path(directory), {"controller": "eye-in-hand-2d", "layout": BANK_LAYOUT,
                                      "hidden": self.network.n_hidden},
                    self.bank.arrays())

    def load_learned(self, directory: Path) -> None:
        """Start from a saved state: its weights, its samples in the memory."""
        bank = self.bank
        description, arrays = load_arrays(Path(directory))
        expect_controller(description, "eye-in-hand-2d", self.network.n_hidden, directory)
        bank.restore(bank.read_state(arrays, f"learned state in {str(directory)!r}"))

    def close(self) -> None:
        if self._bank is not None:
            self._bank.close()
