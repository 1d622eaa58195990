"""A learner bank: one network learned from the same samples in several memories.

The thesis's controllers keep samples at several granularities (4.2.2: hypercubes of bins
of different sizes) and let the learner that fits the newest samples best drive. A
:class:`LearnerBank` holds those learners (one per memory, all of one kind: inline, thread,
process or frozen), offers every sample to all of them and to a short FIFO of the newest
samples, picks the driver on that FIFO, trains it when the controller asks and hands out
its published weights. A bank of one memory is the plain case (one learner, no choice).

Saved state has one key scheme, under a prefix the controller chooses (``""``, or ``j0.``
for joint 0): ``{prefix}l{k}.weights`` (n_weights,), ``{prefix}l{k}.x`` (N, n_inputs),
``{prefix}l{k}.y`` (N, n_outputs) and ``{prefix}l{k}.quality`` (N,), for learner k.
:meth:`LearnerBank.read_state` checks every array before :meth:`LearnerBank.restore`
changes anything.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from handeye_controllers.learning.learner import LEARNERS, Learner
from handeye_controllers.learning.memory import FifoMemory, HypercubeBins, SampleMemory
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.storage import expect
from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError

__all__ = ["BANK_LAYOUT", "BankState", "LearnerBank"]

BANK_LAYOUT = "learner-bank/1"
"""The ``layout`` a saved state's description names when its arrays follow this scheme."""


@dataclass(frozen=True)
class BankState:
    """A checked saved state: per learner, weights (n_weights,), inputs (N, n_inputs),
    targets (N, n_outputs) and qualities (N,)."""

    learners: tuple[tuple[FloatArray, FloatArray, FloatArray, FloatArray], ...]


class LearnerBank:
    """Learners of one network over several memories, fed the same samples.

    Parameters
    ----------
    network : Network
    memories : sequence of SampleMemory
        One per learner, e.g. hypercubes of different granularity.
    weights : ndarray, shape (network.n_weights,)
        Initial weights of every learner.
    learning : str
        Kind of learner, a key of :data:`~handeye_controllers.learning.learner.LEARNERS`.
    recent : int
        Newest samples the driver is picked on.
    **options
        Passed to every learner (``method``, ``evaluations_per_round``, ...).
    """

    def __init__(self, network: Network, memories: Sequence[SampleMemory], weights: FloatArray,
                 *, learning: str, recent: int = 50, **options: object) -> None:
        if not memories:
            raise ValueError("a learner bank needs at least one memory")
        if learning not in LEARNERS:
            raise ConfigError(f"learning must be one of {', '.join(LEARNERS)}, got {learning!r}")
        kind = LEARNERS[learning]
        self.network = network
        self.learners: tuple[Learner, ...] = tuple(
            kind(network, memory, weights, **options) for memory in memories)  # type: ignore[arg-type]
        self.recent = FifoMemory(network.n_inputs, network.n_outputs, capacity=recent)
        self.driver = 0
        """Index of the learner :meth:`select` picked last."""

    def __len__(self) -> int:
        return len(self.learners)

    def add(self, x: FloatArray, y: FloatArray, quality: float = 0.0) -> None:
        """Offer a sample (x (n_inputs,), y (n_outputs,)) to every learner and, where there
        is a driver to pick, to the FIFO."""
        for learner in self.learners:
            learner.add(x, y, quality)
        if len(self.learners) > 1:
            self.recent.add(x, y)

    def select(self) -> Learner:
        """Pick the driver: the learner whose published weights fit the newest samples best
        (the only one, in a bank of one)."""
        if len(self.learners) > 1:
            x, y = self.recent.arrays()
            errors = [learner.fit_error(x, y) for learner in self.learners]
            self.driver = int(np.argmin(errors))
        return self.learners[self.driver]

    @property
    def driving(self) -> Learner:
        """The learner :meth:`select` picked last (the first before any pick)."""
        return self.learners[self.driver]

    def train(self) -> None:
        """Train the driver now if it trains in the caller (an inline learner: one round
        when its samples changed); the other kinds train elsewhere or not at all."""
        self.driving.update()

    def weights(self) -> FloatArray:
        """The driver's published weights (never trains)."""
        return self.driving.weights()

    def forget(self) -> None:
        """Every learner and the FIFO drop their samples (the plant changed)."""
        for learner in self.learners:
            learner.forget()
        self.recent.clear()

    def close(self) -> None:
        for learner in self.learners:
            learner.close()

    # -- saved state ------------------------------------------------------------------------
    def arrays(self, prefix: str = "") -> dict[str, FloatArray]:
        """Every learner's published weights and samples under the bank's key scheme."""
        arrays: dict[str, FloatArray] = {}
        for k, learner in enumerate(self.learners):
            memory = learner.memory
            if isinstance(memory, HypercubeBins):
                x, y, quality = memory.contents()
            else:
                x, y = memory.arrays()
                quality = np.zeros(len(x))
            key = f"{prefix}l{k}."
            arrays[key + "weights"] = learner.published
            arrays[key + "x"], arrays[key + "y"], arrays[key + "quality"] = x, y, quality
        return arrays

    def read_state(self, arrays: Mapping[str, FloatArray], where: str,
                   prefix: str = "") -> BankState:
        """Check a saved state against this bank, changing nothing.

        With as many learners saved as the bank has, learner k gets saved learner k's;
        a state of one learner seeds every learner (its samples then fill each memory
        anew, e.g. a coarser hypercube keeps one per cell). Qualities are optional (a
        state saved without them has quality 0 everywhere). Raises :class:`ConfigError`
        naming ``where`` and the array on anything else.
        """
        saved = 0
        while f"{prefix}l{saved}.weights" in arrays:
            saved += 1
        if saved not in (1, len(self.learners)):
            under = f" under {prefix.rstrip('.')}" if prefix else ""
            raise ConfigError(f"{where} has {saved} learners{under}; this controller has "
                              f"{len(self.learners)} (save as many, or load a state of one "
                              "learner)")
        network = self.network
        learners = []
        for k in range(len(self.learners)):
            key = f"{prefix}l{k if saved == len(self.learners) else 0}."
            x = expect(arrays, key + "x", (None, network.n_inputs), where)
            quality = expect(arrays, key + "quality", (len(x),), where) \
                if key + "quality" in arrays else np.zeros(len(x))
            learners.append((expect(arrays, key + "weights", (network.n_weights,), where), x,
                             expect(arrays, key + "y", (len(x), network.n_outputs), where),
                             quality))
        return BankState(tuple(learners))

    def restore(self, state: BankState) -> None:
        """Put a state from :meth:`read_state` in: weights published, samples offered."""
        for learner, (weights, xs, ys, qualities) in zip(self.learners, state.learners,
                                                          strict=True):
            learner.set_weights(weights)
            for x, y, quality in zip(xs, ys, qualities, strict=True):
                learner.add(x, y, float(quality))
