"""Pre-training the local models (seed 003, Algorithm 1): hyperparameters, then clusters.

The hyperparameters of each output's GP maximise the log marginal likelihood on (a random
subset of) the pre-training data: scikit-learn's ``GaussianProcessRegressor`` with
``ConstantKernel · RBF(ARD) + WhiteKernel`` (L-BFGS-B from two starts; the paper names
conjugate gradients). They are shared by every local model, so a model founded on-line
starts with them too. The samples are then partitioned by k-means on their actuation
(Algorithm 1), in the metric of the similarity kernel: its widths are the fitted actuation
length scales (geometric mean over the outputs), so nearest-centre by distance is
most-similar by ω.
"""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.cluster import KMeans
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from handeye_controllers.gpr.local import Hyperparameters, LocalGPR
from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError

__all__ = ["fit_hyperparameters", "pretrain"]


def fit_hyperparameters(x: FloatArray, y: FloatArray, rng: np.random.Generator
                        ) -> Hyperparameters:
    """Maximum-likelihood σf², σn², ℓ of one output y (N,) over inputs x (N, n), scaled."""
    n = x.shape[1]
    kernel = ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.ones(n), (1e-2, 1e2)) + \
        WhiteKernel(0.1, (1e-6, 1e1))
    gp = GaussianProcessRegressor(kernel, normalize_y=False, n_restarts_optimizer=1,
                                  random_state=int(rng.integers(2**31)))
    with warnings.catch_warnings():  # a bound reached is reported by the values themselves
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp.fit(x, y)
    product, white = gp.kernel_.k1, gp.kernel_.k2
    return Hyperparameters(signal=float(product.k1.constant_value),
                           noise=float(white.noise_level),
                           lengths=np.asarray(product.k2.length_scale, dtype=float).copy())


def pretrain(x: FloatArray, y: FloatArray, rng: np.random.Generator, *, n_actuators: int,
             clusters: int, capacity: int, threshold: float, fit_points: int = 500,
             similarity_scale: float = 1.0) -> LocalGPR:
    """A :class:`LocalGPR` from raw samples x = [a, Δz] (N, n_inputs), y = Δa (N, n_out)."""
    if len(x) < clusters:
        raise ConfigError(f"the pre-training set has {len(x)} samples, fewer than the "
                          f"{clusters} clusters")
    input_scale = np.maximum(np.std(x, axis=0), 1e-9)
    output_scale = np.maximum(np.std(y, axis=0), 1e-9)
    xs, ys = x / input_scale, y / output_scale
    subset = rng.permutation(len(x))[:fit_points]
    hyper = tuple(fit_hyperparameters(xs[subset], ys[subset, s], rng)
                  for s in range(y.shape[1]))
    lengths = np.array([h.lengths[:n_actuators] for h in hyper])
    widths = similarity_scale * np.exp(np.mean(np.log(lengths), axis=0))
    model = LocalGPR(hyper, widths, capacity=capacity, threshold=threshold,
                     input_scale=input_scale, output_scale=output_scale)
    kmeans = KMeans(n_clusters=clusters, n_init=10, random_state=int(rng.integers(2**31)))
    labels = kmeans.fit_predict(xs[:, :n_actuators] / widths)
    for j in range(clusters):
        members = labels == j
        if members.any():
            model.add_model(x[members], y[members])
    return model
