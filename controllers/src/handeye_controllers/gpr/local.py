"""Local Gaussian-process models of the inverse map and their blend (seed 003, II-C).

One GP per output dimension, squared-exponential ARD kernel (eq. 8)
``k(x, x') = σf²·exp(−½·Σ((x − x')/ℓ)²)`` with noise σn², zero prior mean (eq. 9-10: the
change of actuation has zero mean). A :class:`LocalModel` holds at most ``capacity``
samples of one region and keeps, per output, the Cholesky factor of ``K + σn²·I`` and the
prediction vector ``β = (K + σn²·I)⁻¹·y`` up to date as samples come and go
(:mod:`~handeye_controllers.gpr.cholesky`). :class:`LocalGPR` blends the models'
predictions with the similarity of the current actuation to each model's centre (eq. 12)
and routes every new sample to the most similar model, or founds a new one (Algorithm 2).

All quantities are in the models' *scaled* units: inputs divided by ``input_scale`` and
outputs by ``output_scale`` (so that one set of hyperparameter bounds fits pascals and
pixels alike); :class:`LocalGPR` converts at its edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_solve

from handeye_controllers.gpr.cholesky import append, drop_first
from handeye_hal.arrays import FloatArray

__all__ = ["Hyperparameters", "LocalGPR", "LocalModel"]


@dataclass(frozen=True)
class Hyperparameters:
    """Of one output's GP: signal variance σf², noise variance σn² and the length scales
    ℓ (n_inputs,), in scaled units."""

    signal: float
    noise: float
    lengths: FloatArray

    def kernel(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """k(a, b) (len(a), len(b)) for rows of inputs."""
        d = (a[:, None, :] - b[None, :, :]) / self.lengths
        return self.signal * np.exp(-0.5 * np.sum(d * d, axis=-1))


class LocalModel:
    """The samples of one region and, per output, their factor and prediction vector."""

    def __init__(self, hyper: tuple[Hyperparameters, ...], x: FloatArray, y: FloatArray,
                 capacity: int) -> None:
        self.hyper, self.capacity = hyper, capacity
        self.x = np.empty((0, x.shape[1]))
        self.y = np.empty((0, len(hyper)))
        self.factors = [np.zeros((0, 0)) for _ in hyper]
        for xi, yi in zip(x[-capacity:], y[-capacity:], strict=True):
            self.add(xi, yi)

    @property
    def size(self) -> int:
        return len(self.x)

    def add(self, x: FloatArray, y: FloatArray) -> None:
        """Append a sample; at capacity the oldest is removed first (the size never
        exceeds ``capacity``)."""
        if self.size >= self.capacity:
            self.x, self.y = self.x[1:], self.y[1:]
            self.factors = [drop_first(f) for f in self.factors]
        for s, h in enumerate(self.hyper):
            column = h.kernel(self.x, x[None, :])[:, 0]
            self.factors[s] = append(self.factors[s], column, h.signal + h.noise)
        self.x = np.vstack([self.x, x])
        self.y = np.vstack([self.y, y])
        self._betas()

    def _betas(self) -> None:
        self.beta = np.column_stack([cho_solve((f, True), self.y[:, s], check_finite=False)
                                     for s, f in enumerate(self.factors)])

    def predict(self, x: FloatArray) -> FloatArray:
        """Mean prediction (n_outputs,) at one input (eq. 10)."""
        return np.array([h.kernel(self.x, x[None, :])[:, 0] @ self.beta[:, s]
                         for s, h in enumerate(self.hyper)])


class LocalGPR:
    """Local GP models, blended by similarity of the actuation to their centres.

    Parameters
    ----------
    hyper : tuple of Hyperparameters
        One per output, shared by every local model (fitted once on the pre-training data).
    widths : ndarray, shape (n_actuators,)
        Widths of the similarity kernel ω(a, c) = exp(−½·Σ((a − c)/w)²) (scaled units).
    capacity : int
        Most samples per local model (the paper: 300).
    threshold : float
        A sample whose best similarity is below this founds a new local model.
    input_scale, output_scale : ndarray
        Scaled = raw / scale.
    """

    def __init__(self, hyper: tuple[Hyperparameters, ...], widths: FloatArray, *,
                 capacity: int, threshold: float, input_scale: FloatArray,
                 output_scale: FloatArray) -> None:
        self.hyper, self.widths = hyper, np.asarray(widths, dtype=float)
        self.capacity, self.threshold = capacity, threshold
        self.input_scale = np.asarray(input_scale, dtype=float)
        self.output_scale = np.asarray(output_scale, dtype=float)
        self.models: list[LocalModel] = []
        self.centres = np.empty((0, len(self.widths)))

    @property
    def n_actuators(self) -> int:
        return len(self.widths)

    def add_model(self, x: FloatArray, y: FloatArray) -> None:
        """A local model of raw samples x (N, n_inputs), y (N, n_outputs)."""
        xs, ys = x / self.input_scale, y / self.output_scale
        self.models.append(LocalModel(self.hyper, xs, ys, self.capacity))
        self._centre(len(self.models) - 1)

    def _centre(self, j: int) -> None:
        """Alg. 2, line 11: a model's centre is the mean actuation of its samples."""
        centre = self.models[j].x[:, :self.n_actuators].mean(axis=0)
        if j == len(self.centres):
            self.centres = np.vstack([self.centres, centre])
        else:
            self.centres[j] = centre

    def similarities(self, a: FloatArray) -> FloatArray:
        """ω(a, c_j) of a raw actuation to every centre (n_models,)."""
        scaled = np.asarray(a, dtype=float) / self.input_scale[:self.n_actuators]
        d = (self.centres - scaled) / self.widths
        return np.exp(-0.5 * np.sum(d * d, axis=1))

    def predict(self, x: FloatArray) -> FloatArray:
        """The blended prediction (eq. 12) at a raw input [a, Δz*] (raw outputs)."""
        x = np.asarray(x, dtype=float)
        weights = self.similarities(x[:self.n_actuators])
        if weights.sum() < 1e-12:  # far from every centre: the nearest model alone
            weights = (weights == weights.max()).astype(float)
        scaled = x / self.input_scale
        keep = np.nonzero(weights > 1e-6 * weights.max())[0]  # the rest add nothing
        blend = sum(weights[j] * self.models[j].predict(scaled) for j in keep)
        return np.asarray(blend) / weights[keep].sum() * self.output_scale

    def update(self, x: FloatArray, y: FloatArray) -> int:
        """Algorithm 2: add a raw sample to the most similar model, or found a new one
        below ``threshold``; return the model's index."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        weights = self.similarities(x[:self.n_actuators])
        best = int(np.argmax(weights)) if len(weights) else -1
        if best < 0 or weights[best] < self.threshold:
            self.add_model(x[None, :], y[None, :])
            return len(self.models) - 1
        self.models[best].add(x / self.input_scale, y / self.output_scale)
        self._centre(best)
        return best
