"""Learners: train a network on a sample memory and publish weights (thesis 4.2.4).

The thesis splits the controller (``connel``) from the learner (``lummel``): samples flow
to the learner, weights flow back, and the control tick never waits for learning. Here:

- :class:`BackgroundLearner` trains in a thread, forever warm-starting from its last
  weights on the memory's current content; ``weights()`` returns the newest published
  weights at once. For real-time runs.
- :class:`InlineLearner` does one bounded round of training inside ``weights()``. It is
  deterministic (same seed, same run), which simulated experiments need, at the price of
  a bounded cost in the tick.

Several learners (e.g. over bins of different granularity) can feed one controller:
:func:`best_learner` picks the one whose weights fit the newest samples best.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence

import numpy as np

from handeye_controllers.learning.memory import SampleMemory
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.optimizers import minimize
from handeye_hal.arrays import FloatArray

__all__ = ["BackgroundLearner", "InlineLearner", "Learner", "best_learner"]

log = logging.getLogger(__name__)


class Learner:
    """Common part: a network shape, a memory, published weights.

    Parameters
    ----------
    network : Network
    memory : SampleMemory
    weights : ndarray, shape (network.n_weights,)
        Initial weights.
    method : str
        Minimiser (see :func:`~handeye_controllers.learning.optimizers.minimize`).
    evaluations_per_round : int
        Error-and-gradient evaluations of one training round.
    min_samples : int
        Do not train on fewer samples.
    weight_decay : float
        Penalty ``weight_decay·N·|w|²`` added to the summed error over N samples; it keeps
        the network from exploiting near-collinear inputs (such as θ', θ'[i+1] and θ'').
    """

    def __init__(self, network: Network, memory: SampleMemory, weights: FloatArray, *,
                 method: str = "cg", evaluations_per_round: int = 20,
                 min_samples: int = 5, weight_decay: float = 0.0) -> None:
        if weights.shape != (network.n_weights,):
            raise ValueError(f"weights: expected ({network.n_weights},), got {weights.shape}")
        self.network = network
        self.memory = memory
        self.method = method
        self.evaluations_per_round = evaluations_per_round
        self.min_samples = min_samples
        self.weight_decay = weight_decay
        self._published = weights.copy()
        self.rounds = 0
        self.last_error = np.inf

    def add(self, x: FloatArray, y: FloatArray, quality: float = 0.0) -> bool:
        """Offer a sample to the memory."""
        return self.memory.add(x, y, quality)

    def weights(self) -> FloatArray:
        """The newest published weights (never blocks on training)."""
        return self._published

    @property
    def published(self) -> FloatArray:
        """The weights published last, without training (what a saved state holds)."""
        return self._published

    def set_weights(self, weights: FloatArray) -> None:
        self._published = np.array(weights, dtype=float)

    def train_round(self) -> bool:
        """One round of training on the memory's content; False when there is too little."""
        x, y = self.memory.arrays()
        if len(x) < self.min_samples:
            return False
        network = self.network
        decay = self.weight_decay * len(x)

        def objective(w: FloatArray) -> tuple[float, FloatArray]:
            error, gradient = network.error_and_gradient(w, x, y)
            return error + decay * float(w @ w), gradient + 2 * decay * w

        result = minimize(objective, self._published, self.method,
                          max_evaluations=self.evaluations_per_round)
        if np.all(np.isfinite(result.weights)):
            self._published = result.weights  # one reference swap: readers see old or new
            self.last_error = network.error(result.weights, x, y) / len(x)
        self.rounds += 1
        return True

    def fit_error(self, x: FloatArray, y: FloatArray) -> float:
        """Mean squared error of the published weights on (x, y)."""
        if len(x) == 0:
            return np.inf
        return self.network.error(self._published, x, y) / len(x)

    def close(self) -> None:
        """Stop training; idempotent."""


class InlineLearner(Learner):
    """Trains one round in each :meth:`weights` call: deterministic, bounded cost."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._seen = -1

    def weights(self) -> FloatArray:
        if (self.memory.version != self._seen or self.rounds == 0) and self.train_round():
            self._seen = self.memory.version
        return self._published


class BackgroundLearner(Learner):
    """Trains in a daemon thread; :meth:`weights` returns at once with the newest weights."""

    def __init__(self, *args: object, idle_wait: float = 0.005, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._stop = threading.Event()
        self._idle_wait = idle_wait
        self._thread = threading.Thread(target=self._run, name="handeye-learner", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        seen = -1
        while not self._stop.is_set():
            version = self.memory.version
            try:
                trained = self.train_round()
            except Exception:  # a learner must never take the control loop down
                log.exception("background learner failed; it keeps its last weights")
                trained = False
            if not trained or version == seen:
                self._stop.wait(self._idle_wait)
            seen = version

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)


def best_learner(learners: Sequence[Learner], x: FloatArray, y: FloatArray) -> Learner:
    """The learner whose weights fit the samples (x, y) best (e.g. the newest ones)."""
    return min(learners, key=lambda learner: learner.fit_error(x, y))
