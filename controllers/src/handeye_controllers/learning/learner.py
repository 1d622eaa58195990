"""Learners: train a network on a sample memory and publish weights (thesis 4.2.4).

The thesis splits the controller (``connel``) from the learner (``lummel``): samples flow
to the learner, weights flow back, and the control tick never waits for learning. Here:

- :class:`BackgroundLearner` trains in a thread, forever warm-starting from its last
  weights on the memory's current content; ``weights()`` returns the newest published
  weights at once. For real-time runs.
- :class:`InlineLearner` does one bounded round of training when the controller calls
  ``update()`` (``weights()`` never trains). It is deterministic (same seed, same run),
  which simulated experiments need, at the price of a bounded cost in the tick.
- :class:`ProcessLearner` trains in a process of its own (``lummel``), so it shares
  neither the tick's time nor its interpreter lock; for real-time runs on several cores.
- :class:`FrozenLearner` never trains: to run a learned state unchanged.

``LEARNERS`` maps the controllers' ``learning`` parameter (``"inline"``, ``"thread"``,
``"process"``, ``"frozen"``) to these classes.

Several learners (e.g. over bins of different granularity) feed one controller through a
:class:`~handeye_controllers.learning.bank.LearnerBank`, which picks the one whose weights
fit the newest samples best.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading

import numpy as np

from handeye_controllers.learning.memory import SampleMemory
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.optimizers import minimize
from handeye_hal.arrays import FloatArray

__all__ = ["BackgroundLearner", "FrozenLearner", "InlineLearner", "LEARNERS", "Learner",
           "ProcessLearner"]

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
    refill : int
        After :meth:`forget`, keep the weights until the memory holds this many samples
        again (or ten times as many have been offered, for a memory that never holds so
        many): a round on a handful of samples would fit them and nothing else.
    """

    def __init__(self, network: Network, memory: SampleMemory, weights: FloatArray, *,
                 method: str = "cg", evaluations_per_round: int = 20,
                 min_samples: int = 5, weight_decay: float = 0.0, refill: int = 50) -> None:
        if weights.shape != (network.n_weights,):
            raise ValueError(f"weights: expected ({network.n_weights},), got {weights.shape}")
        self.network = network
        self.memory = memory
        self.method = method
        self.evaluations_per_round = evaluations_per_round
        self.min_samples = min_samples
        self.weight_decay = weight_decay
        self.refill = refill
        self._refilling: int | None = None  # samples offered since forget(), while waiting
        self._published = weights.copy()
        self.rounds = 0
        self.last_error = np.inf

    def add(self, x: FloatArray, y: FloatArray, quality: float = 0.0) -> bool:
        """Offer a sample to the memory."""
        if self._refilling is not None:
            self._refilling += 1
        return self.memory.add(x, y, quality)

    def forget(self) -> None:
        """Drop every stored sample (the plant changed); the weights stay, and learn from
        the new samples once there are ``refill`` of them. A round already under way
        (thread or process) still publishes what it found on the old samples."""
        self.memory.clear()
        self._refilling = 0

    def update(self) -> None:
        """Train now, in the caller, if this learner trains there (:class:`InlineLearner`:
        one round when its samples changed); the others train elsewhere or not at all."""

    def weights(self) -> FloatArray:
        """The newest published weights (never trains, never blocks on training)."""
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
        if self._refilling is not None:
            if len(x) < self.refill and self._refilling < 10 * self.refill:
                return False
            self._refilling = None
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
    """Trains one round in each :meth:`update` call whose samples changed (or before the
    first round): deterministic, bounded cost, in the controller's tick."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._seen = -1

    def update(self) -> None:
        if (self.memory.version != self._seen or self.rounds == 0) and self.train_round():
            self._seen = self.memory.version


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


BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread-pool sizes a learner process is started with (one each)."""


class ProcessLearner(Learner):
    """Trains in a process of its own (the thesis's ``lummel``, 4.2.4): the control tick
    never waits for learning, nor shares an interpreter lock with it.

    Samples go to the learner process as they come (framed float64 on its standard input,
    :mod:`~handeye_controllers.learning.frames`; nothing is pickled); after each round it
    sends its newest weights back, which a reader thread swaps in, so :meth:`weights`
    never blocks. The memory here mirrors the learner's (the same samples go into both), so
    what was learned can be saved from this side. :meth:`close` stops the process; it also
    stops on its own when this process ends, however it ends (its input closes).
    """

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        import subprocess
        import sys

        from handeye_controllers.learning.frames import write_array, write_json

        # its own session: a Ctrl-C at the terminal reaches the controller, which then
        # stops the learner in order, and not the learner in the middle of a round
        # one BLAS thread: a learner that trains on every core takes the control loop's
        # core too (measured: tick p99 +34-57 % with the default thread pool)
        env = {**os.environ, **{k: "1" for k in BLAS_THREADS}}
        self._process = subprocess.Popen(
            [sys.executable, "-m", "handeye_controllers.learning.lummel"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            start_new_session=True, env=env)
        assert self._process.stdin is not None
        self._lock = threading.Lock()  # one writer of frames at a time
        network = self.network
        write_json(self._process.stdin, {
            "network": [network.n_inputs, network.n_hidden, network.n_outputs,
                        network.activation],
            "memory": self.memory.spec(), "method": self.method,
            "evaluations_per_round": self.evaluations_per_round,
            "min_samples": self.min_samples, "weight_decay": self.weight_decay,
            "refill": self.refill})
        write_array(self._process.stdin, b"W", self._published)
        self._reader = threading.Thread(target=self._receive, name="handeye-lummel-reader",
                                        daemon=True)
        self._reader.start()

    def _receive(self) -> None:
        from handeye_controllers.learning.frames import FrameError, read_frame

        stream = self._process.stdout
        assert stream is not None
        n = self.network.n_weights
        try:
            while (frame := read_frame(stream)) is not None:
                kind, data = frame
                if kind != "W" or data.size != n + 1:
                    raise FrameError(f"expected weights of {n + 1} values, got {kind!r}")
                if np.all(np.isfinite(data)):
                    self.last_error = float(data[0])
                    self._published = data[1:]  # one reference swap
                    self.rounds += 1
        except (FrameError, OSError, ValueError) as exc:
            log.warning("the learner process sent something unreadable (%s); keeping its "
                        "last weights", exc)

    def set_weights(self, weights: FloatArray) -> None:
        """Publish ``weights`` here and send them to the learner process, which trains on
        from them (a loaded state; before, it went on from its own and the next round's
        weights replaced the loaded ones)."""
        from handeye_controllers.learning.frames import write_array

        super().set_weights(weights)
        stdin = self._process.stdin
        if stdin is None or stdin.closed:
            return
        with contextlib.suppress(BrokenPipeError, OSError), self._lock:
            write_array(stdin, b"W", self._published)

    def add(self, x: FloatArray, y: FloatArray, quality: float = 0.0) -> bool:
        from handeye_controllers.learning.frames import write_array

        stored = self.memory.add(x, y, quality)
        stdin = self._process.stdin
        if stdin is None or stdin.closed:
            return stored
        try:
            with self._lock:
                write_array(stdin, b"S", np.r_[quality, np.ravel(x), np.ravel(y)])
        except (BrokenPipeError, OSError):
            if self._process.poll() is not None:
                log.warning("the learner process ended (exit %s): %s; the controller "
                            "goes on with its last weights", self._process.returncode,
                            self._stderr_tail())
                stdin.close()
        return stored

    def forget(self) -> None:
        from handeye_controllers.learning.frames import write_forget

        super().forget()
        stdin = self._process.stdin
        if stdin is not None and not stdin.closed:
            with contextlib.suppress(BrokenPipeError, OSError), self._lock:
                write_forget(stdin)

    def _stderr_tail(self) -> str:
        if self._process.stderr is None:
            return ""
        try:
            return self._process.stderr.read(2000).decode(errors="replace").strip()
        except OSError:
            return ""

    def close(self) -> None:
        from handeye_controllers.learning.frames import write_stop

        process = self._process
        if process.poll() is None:
            try:
                with self._lock:
                    assert process.stdin is not None
                    write_stop(process.stdin)
                    process.stdin.close()
            except (BrokenPipeError, OSError, ValueError):
                pass
            try:
                process.wait(timeout=5.0)
            except Exception:  # it does not stop: it must not outlive the run
                process.kill()
                process.wait(timeout=5.0)
        self._reader.join(timeout=5.0)
        for stream in (process.stdin, process.stdout, process.stderr):
            if stream is not None and not stream.closed:
                stream.close()


class FrozenLearner(Learner):
    """Never trains: the weights stay as they were given or loaded (samples are kept)."""


LEARNERS: dict[str, type[Learner]] = {"inline": InlineLearner, "thread": BackgroundLearner,
                                      "process": ProcessLearner, "frozen": FrozenLearner}
"""The learner of each value of a controller's ``learning`` parameter."""
