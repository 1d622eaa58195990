"""Feed-forward networks: one hidden layer (sigmoid or tanh), linear outputs.

Weights live in one flat vector so that any minimiser can work on them; the error over a
whole sample set and its analytic gradient come from one forward and one backward pass.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError

__all__ = ["Network"]

Activation = Literal["sigmoid", "tanh"]

MAX_WEIGHTS = 1_000_000
"""Most weights of one network: its learners keep several copies and a sample set times
the hidden layer in memory (a 10^8-unit layer asked for 429 GiB)."""


@dataclass(frozen=True)
class Network:
    """Shape of a network ``n_inputs → n_hidden → n_outputs``.

    The flat weight vector holds, in order, W1 (n_hidden, n_inputs), b1 (n_hidden,),
    W2 (n_outputs, n_hidden), b2 (n_outputs,).

    >>> net = Network(2, 3, 1)
    >>> w = net.initial_weights(np.random.default_rng(0))
    >>> net.forward(w, np.zeros((5, 2))).shape
    (5, 1)
    """

    n_inputs: int
    n_hidden: int
    n_outputs: int
    activation: Activation = "sigmoid"

    def __post_init__(self) -> None:
        for name in ("n_inputs", "n_hidden", "n_outputs"):
            if getattr(self, name) < 1:
                raise ConfigError(f"a network needs at least one unit per layer, got "
                                  f"{name} = {getattr(self, name)}")
        if self.n_weights > MAX_WEIGHTS:
            raise ConfigError(f"a network of {self.n_inputs} → {self.n_hidden} → "
                              f"{self.n_outputs} units has {self.n_weights} weights; at most "
                              f"{MAX_WEIGHTS} (the thesis's networks have tens to hundreds of "
                              "hidden units): use fewer hidden units")

    @property
    def n_weights(self) -> int:
        return self.n_hidden * (self.n_inputs + 1) + self.n_outputs * (self.n_hidden + 1)

    def initial_weights(self, rng: np.random.Generator, scale: float = 1.0) -> FloatArray:
        """Random weights, uniform in ±scale/√fan-in per layer."""
        h, i, o = self.n_hidden, self.n_inputs, self.n_outputs
        first = rng.uniform(-1, 1, h * (i + 1)) * scale / np.sqrt(i + 1)
        second = rng.uniform(-1, 1, o * (h + 1)) * scale / np.sqrt(h + 1)
        return np.concatenate([first, second])

    def unpack(self, w: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        h, i, o = self.n_hidden, self.n_inputs, self.n_outputs
        if w.shape != (self.n_weights,):
            raise ValueError(f"weights: expected shape ({self.n_weights},), got {w.shape}")
        a = h * i
        w1 = w[:a].reshape(h, i)
        b1 = w[a:a + h]
        w2 = w[a + h:a + h + o * h].reshape(o, h)
        b2 = w[a + h + o * h:]
        return w1, b1, w2, b2

    def _hidden(self, z: FloatArray) -> FloatArray:
        if self.activation == "tanh":
            return np.tanh(z)
        return 0.5 * (1.0 + np.tanh(0.5 * z))  # the logistic sigmoid, overflow-free

    def forward(self, w: FloatArray, x: FloatArray) -> FloatArray:
        """Outputs, shape (N, n_outputs), for inputs x of shape (N, n_inputs)."""
        w1, b1, w2, b2 = self.unpack(w)
        return self._hidden(x @ w1.T + b1) @ w2.T + b2

    def error(self, w: FloatArray, x: FloatArray, y: FloatArray) -> float:
        """Summed squared error ``E = Σ (output − target)²`` over samples and outputs."""
        return float(np.sum((self.forward(w, x) - y) ** 2))

    def error_and_gradient(self, w: FloatArray, x: FloatArray, y: FloatArray
                           ) -> tuple[float, FloatArray]:
        """``E`` (see :meth:`error`) and ``dE/dw``, shape (n_weights,), over the whole set."""
        w1, b1, w2, b2 = self.unpack(w)
        hidden = self._hidden(x @ w1.T + b1)
        residual = hidden @ w2.T + b2 - y
        delta_out = 2.0 * residual  # dE/d(output)
        grad_w2 = delta_out.T @ hidden
        grad_b2 = delta_out.sum(axis=0)
        back = delta_out @ w2
        if self.activation == "tanh":
            back = back * (1.0 - hidden**2)
        else:
            back = back * hidden * (1.0 - hidden)
        grad_w1 = back.T @ x
        grad_b1 = back.sum(axis=0)
        gradient = np.concatenate([grad_w1.ravel(), grad_b1, grad_w2.ravel(), grad_b2])
        return float(np.sum(residual**2)), gradient
