"""The learner process (the thesis's ``lummel``, 4.2.4): ``python -m
handeye_controllers.learning.lummel``.

It reads frames (:mod:`~handeye_controllers.learning.frames`) on standard input — first its
configuration and initial weights, then samples — keeps them in its own sample memory,
trains round after round whenever there are new samples, and writes its newest weights
to standard output after each round. It stops at a stop frame, or when standard input
closes (the controller's process ended, also by a crash). Ctrl-C is left to the
controller, which stops it.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import threading
import time
from typing import IO

import numpy as np

from handeye_controllers.learning.frames import read_frame, write_array
from handeye_controllers.learning.learner import Learner
from handeye_controllers.learning.memory import memory_from_spec
from handeye_controllers.learning.network import Network

__all__ = ["IDLE_WAIT", "main"]

IDLE_WAIT = 0.005
"""Pause between rounds when no sample came [s], as the thread learner's."""
PUBLISH_INTERVAL = 0.005
"""Shortest time between two weight frames [s]: each wakes the controller's reader."""


def _receive(stream: IO[bytes], learner: Learner, stop: threading.Event,
             arrived: threading.Event, replaced: list[np.ndarray]) -> None:
    """Put every sample that arrives into the memory until stop or end of input; weights
    that arrive (a loaded state) go to ``replaced``, taken up before the next round."""
    n_in, n_out = learner.network.n_inputs, learner.network.n_outputs
    try:
        while (frame := read_frame(stream)) is not None and frame[0] != "Q":
            kind, data = frame
            if kind == "F":
                learner.forget()
                continue
            if kind == "W":
                if data.size != learner.network.n_weights:
                    raise ValueError(f"expected weights of {learner.network.n_weights} "
                                     f"values, got {data.size}")
                replaced.append(np.array(data, dtype=float))
                arrived.set()
                continue
            if kind != "S" or data.size != 1 + n_in + n_out:
                raise ValueError(f"expected a sample of {1 + n_in + n_out} values, got "
                                 f"{kind!r} of {getattr(data, 'size', '?')}")
            learner.add(data[1:1 + n_in], data[1 + n_in:], float(data[0]))
            arrived.set()
    except ValueError as exc:
        print(f"lummel: {exc}", file=sys.stderr)
    finally:
        stop.set()
        arrived.set()


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the controller stops us
    with contextlib.suppress(OSError):  # the control loop comes first where cores are few
        os.nice(10)
    source, sink = sys.stdin.buffer, sys.stdout.buffer
    config = read_frame(source)
    weights = read_frame(source)
    if config is None or config[0] != "C" or weights is None or weights[0] != "W":
        print("lummel: expected a configuration and the initial weights", file=sys.stderr)
        return 2
    c = config[1]
    n_inputs, n_hidden, n_outputs, activation = c["network"]
    network = Network(n_inputs, n_hidden, n_outputs, activation)
    learner = Learner(network, memory_from_spec(c["memory"]), weights[1],
                      method=c["method"], evaluations_per_round=c["evaluations_per_round"],
                      min_samples=c["min_samples"], weight_decay=c["weight_decay"],
                      refill=c.get("refill", 50))
    stop, arrived = threading.Event(), threading.Event()
    replaced: list[np.ndarray] = []  # weights sent while we run (a loaded state)
    reader = threading.Thread(target=_receive, args=(source, learner, stop, arrived, replaced),
                              daemon=True)
    reader.start()
    seen, published = -1, -math.inf
    try:
        while not stop.is_set():
            latest = None
            while replaced:  # between rounds (a round under way would overwrite them); the
                latest = replaced.pop(0)  # newest wins, none is lost to a race
            if latest is not None:
                learner.set_weights(latest)
            version = learner.memory.version
            if not learner.train_round():  # too few samples yet
                arrived.wait(0.05)
                arrived.clear()
                continue
            now = time.monotonic()
            if now - published >= PUBLISH_INTERVAL:  # the controller needs no more often
                write_array(sink, b"W", np.r_[learner.last_error, learner.published])
                published = now
            if version == seen:  # nothing new: keep refining, but let samples in first
                arrived.wait(IDLE_WAIT)
                arrived.clear()
            seen = version
    except (BrokenPipeError, OSError):
        return 0  # the controller is gone
    return 0


if __name__ == "__main__":  # pragma: no cover - run as a program
    sys.exit(main())
