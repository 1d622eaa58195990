"""Sample memories: the hypercube of bins (thesis 4.2.2) and a FIFO short-term memory.

Both hold (input, target) pairs and hand them to a learner as two arrays; both are
thread-safe, since a controller adds samples while a background learner reads them.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["FifoMemory", "HypercubeBins", "SampleMemory", "memory_from_spec"]


class SampleMemory:
    """Interface of a sample memory."""

    n_inputs: int
    n_outputs: int
    version: int
    """Increases whenever the content changes (learners use it to skip idle work)."""

    def add(self, x: FloatArray, y: FloatArray, quality: float = 0.0) -> bool:
        """Offer one sample; return whether it was stored."""
        raise NotImplementedError

    def arrays(self) -> tuple[FloatArray, FloatArray]:
        """All stored samples: inputs (N, n_inputs) and targets (N, n_outputs)."""
        raise NotImplementedError

    def clear(self) -> None:
        """Drop every stored sample."""
        raise NotImplementedError

    def __len__(self) -> int:
        raise NotImplementedError

    def spec(self) -> dict[str, Any]:
        """The memory's configuration as plain JSON data (:func:`memory_from_spec`)."""
        raise NotImplementedError


def memory_from_spec(spec: dict[str, Any]) -> SampleMemory:
    """An empty memory of the configuration ``spec`` (from :meth:`SampleMemory.spec`)."""
    kind = spec.get("kind")
    if kind == "fifo":
        return FifoMemory(int(spec["n_inputs"]), int(spec["n_outputs"]), int(spec["capacity"]))
    if kind == "hypercube":
        return HypercubeBins(spec["low"], spec["high"], spec["granularity"],
                             int(spec["n_outputs"]), replace=spec["replace"],
                             max_age=int(spec["max_age"]))
    raise ValueError(f"unknown memory kind {kind!r}")


def _checked(x: FloatArray, y: FloatArray, n_in: int, n_out: int) -> tuple[FloatArray,
                                                                            FloatArray]:
    x = np.asarray(x, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    if x.shape != (n_in,) or y.shape != (n_out,):
        raise ValueError(f"sample of shapes {x.shape} -> {y.shape}, expected ({n_in},) -> "
                         f"({n_out},)")
    return x, y


class FifoMemory(SampleMemory):
    """The newest ``capacity`` samples (ICANN-91's 100-sample short-term memory)."""

    def __init__(self, n_inputs: int, n_outputs: int, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.n_inputs, self.n_outputs, self.capacity = n_inputs, n_outputs, capacity
        self._samples: deque[tuple[FloatArray, FloatArray]] = deque(maxlen=capacity)
        self._lock = threading.Lock()
        self.version = 0

    def add(self, x: FloatArray, y: FloatArray, quality: float = 0.0) -> bool:
        sample = _checked(x, y, self.n_inputs, self.n_outputs)
        with self._lock:
            self._samples.append(sample)
            self.version += 1
        return True

    def arrays(self) -> tuple[FloatArray, FloatArray]:
        with self._lock:
            samples = list(self._samples)
        if not samples:
            return np.zeros((0, self.n_inputs)), np.zeros((0, self.n_outputs))
        return np.array([s[0] for s in samples]), np.array([s[1] for s in samples])

    def clear(self) -> None:
        with self._lock:
            self._samples.clear()
            self.version += 1

    def __len__(self) -> int:
        return len(self._samples)

    def spec(self) -> dict[str, Any]:
        return {"kind": "fifo", "n_inputs": self.n_inputs, "n_outputs": self.n_outputs,
                "capacity": self.capacity}


class HypercubeBins(SampleMemory):
    """One sample per cell of a grid over the input space.

    The input range ``[low, high]`` of each dimension is split into ``granularity`` equal
    bins (a coarse grid holds few samples and adapts fast; a fine one is accurate but slow
    to forget). Inputs outside the range fall into the edge bins. A new sample replaces the
    one in its cell when it is at least as good (``replace="better"``: lower or equal
    ``quality``, e.g. 0 for "perfect" and 1 for "imperfect" samples), or always
    (``replace="newer"``).

    Parameters
    ----------
    low, high : sequence of float, length n_inputs
    granularity : int or sequence of int
        Bins per input dimension.
    n_outputs : int
    replace : "better" or "newer"
    max_age : int
        Forget a sample once this many newer samples have been offered (0: never). A
        finite age lets the memory follow a change of the plant: old samples in cells the
        plant no longer visits would otherwise contradict the new ones for ever.
    """

    def __init__(self, low: Sequence[float], high: Sequence[float],
                 granularity: int | Sequence[int], n_outputs: int,
                 replace: Literal["better", "newer"] = "better", max_age: int = 0) -> None:
        self.low = np.asarray(low, dtype=float)
        self.high = np.asarray(high, dtype=float)
        if self.low.shape != self.high.shape or self.low.ndim != 1:
            raise ValueError("low and high must be vectors of the same length")
        if np.any(self.high <= self.low):
            raise ValueError(f"every high must exceed its low: {self.low} .. {self.high}")
        self.n_inputs, self.n_outputs = self.low.size, n_outputs
        cells = np.broadcast_to(np.asarray(granularity, dtype=int), self.low.shape)
        if np.any(cells < 1):
            raise ValueError(f"granularity must be >= 1 per dimension, got {cells}")
        self.granularity = cells.copy()
        if replace not in ("better", "newer"):
            raise ValueError(f"replace must be 'better' or 'newer', got {replace!r}")
        self.replace = replace
        if max_age < 0:
            raise ValueError(f"max_age must be >= 0, got {max_age}")
        self.max_age = max_age
        self._offered = 0
        # cell -> (input, target, quality, when it was stored, counted in offered samples)
        self._cells: dict[tuple[int, ...], tuple[FloatArray, FloatArray, float, int]] = {}
        self._lock = threading.Lock()
        self.version = 0

    def cell(self, x: FloatArray) -> tuple[int, ...]:
        """Index of the bin holding input ``x``."""
        scaled = (np.asarray(x, dtype=float) - self.low) / (self.high - self.low)
        index = np.clip(np.floor(scaled * self.granularity), 0, self.granularity - 1)
        return tuple(int(i) for i in index)

    def add(self, x: FloatArray, y: FloatArray, quality: float = 0.0) -> bool:
        x, y = _checked(x, y, self.n_inputs, self.n_outputs)
        key = self.cell(x)
        with self._lock:
            self._offered += 1
            held = self._cells.get(key)
            if (held is not None and self.replace == "better" and quality > held[2]
                    and not self._expired(held)):
                return False
            self._cells[key] = (x, y, float(quality), self._offered)
            self.version += 1
            if self.max_age and self._offered % self.max_age == 0:
                self._forget()
        return True

    def _expired(self, sample: tuple[FloatArray, FloatArray, float, int]) -> bool:
        return bool(self.max_age) and self._offered - sample[3] >= self.max_age

    def _forget(self) -> None:
        for key in [k for k, s in self._cells.items() if self._expired(s)]:
            del self._cells[key]

    def arrays(self) -> tuple[FloatArray, FloatArray]:
        with self._lock:
            if self.max_age:
                self._forget()
            samples = list(self._cells.values())
        if not samples:
            return np.zeros((0, self.n_inputs)), np.zeros((0, self.n_outputs))
        return np.array([s[0] for s in samples]), np.array([s[1] for s in samples])

    def contents(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Inputs (N, n_inputs), targets (N, n_outputs) and qualities (N,), read at once
        (expired samples dropped first, as :meth:`arrays` does)."""
        with self._lock:
            if self.max_age:
                self._forget()
            samples = list(self._cells.values())
        if not samples:
            return np.zeros((0, self.n_inputs)), np.zeros((0, self.n_outputs)), np.zeros(0)
        return (np.array([s[0] for s in samples]), np.array([s[1] for s in samples]),
                np.array([s[2] for s in samples]))

    def clear(self) -> None:
        with self._lock:
            self._cells.clear()
            self.version += 1

    def __len__(self) -> int:
        return len(self._cells)

    def spec(self) -> dict[str, Any]:
        return {"kind": "hypercube", "low": self.low.tolist(), "high": self.high.tolist(),
                "granularity": self.granularity.tolist(), "n_outputs": self.n_outputs,
                "replace": self.replace, "max_age": self.max_age}
