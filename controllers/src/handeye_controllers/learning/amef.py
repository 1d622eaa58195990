"""AMEF network sizing (thesis 2.2, 4.2.5, 5.5.7; after Vysniauskas et al.).

The approximation error of a network with κ hidden units trained on N samples is modelled
as a sum of inverse powers (eq. 2.18/4.4),

    ε(κ, N) ≈ Σ_{p = pmin..pmax} Σ_{i + j = p} α_ij / (N^i κ^j),

or with a square-root dependence on N (eq. 5.42, the thesis's choice for chapter 5),

    ε(κ, N) ≈ Σ_p Σ_{i + j = p} α_ij / (N^{i/2} κ^j).

The model is linear in the α_ij, so it is fitted by least squares to the mean errors of a
grid of (κ, N) networks (Monte-Carlo repeats, each scored on held-out samples); pmin and
pmax are the pair whose fit predicts left-out grid points best (leave-one-out). The
computational cost of a network is ∝ κ·N (eq. 2.16), so the cheapest network of a wanted
accuracy ε0 (2.17) lies where the contour ε = ε0 touches a hyperbola κ·N = const:
``κ·∂ε/∂κ = N·∂ε/∂N`` (Lagrange). Those points, for every ε0, are the minimal-resources
line (figures 2.3, 5.15).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, Literal

import numpy as np
from scipy.optimize import brentq

from handeye_hal.arrays import FloatArray

__all__ = ["AmefModel", "SizingGrid", "choose_orders", "fit_amef", "minimal_resources",
           "size_grid", "train_network"]

Form = Literal["power", "sqrt"]
TrainAll = Callable[[Callable[..., Any], Sequence[tuple[Any, ...]]], list[Any]]
"""Runs a function over argument tuples and returns the results in order."""


def _terms(pmin: int, pmax: int) -> list[tuple[int, int]]:
    """The (i, j) of every term of orders pmin..pmax (i + j = p)."""
    return [(i, p - i) for p in range(pmin, pmax + 1) for i in range(p + 1)]


@dataclass(frozen=True)
class AmefModel:
    """A fitted AMEF(pmin, pmax): ``coefficients[k]`` belongs to ``terms[k] = (i, j)``."""

    pmin: int
    pmax: int
    form: Form
    terms: tuple[tuple[int, int], ...]
    coefficients: FloatArray

    def design(self, hidden: FloatArray, samples: FloatArray) -> FloatArray:
        """The columns 1/(N^i κ^j) (or N^{i/2}) at the points (n_points, n_terms)."""
        k = np.asarray(hidden, dtype=float).reshape(-1, 1)
        n = np.asarray(samples, dtype=float).reshape(-1, 1)
        exponent = 0.5 if self.form == "sqrt" else 1.0
        i = np.array([t[0] for t in self.terms], dtype=float)
        j = np.array([t[1] for t in self.terms], dtype=float)
        return 1.0 / (n ** (exponent * i) * k**j)

    def __call__(self, hidden: FloatArray | float, samples: FloatArray | float) -> FloatArray:
        """ε at (κ, N), broadcast."""
        k, n = np.broadcast_arrays(np.asarray(hidden, float), np.asarray(samples, float))
        return (self.design(k.ravel(), n.ravel()) @ self.coefficients).reshape(k.shape)

    def gradient(self, hidden: float, samples: float) -> tuple[float, float]:
        """(∂ε/∂κ, ∂ε/∂N) at one point."""
        exponent = 0.5 if self.form == "sqrt" else 1.0
        d_k = d_n = 0.0
        for (i, j), a in zip(self.terms, self.coefficients, strict=True):
            value = a / (samples ** (exponent * i) * hidden**j)
            d_k += -j * value / hidden
            d_n += -exponent * i * value / samples
        return d_k, d_n


def fit_amef(hidden: FloatArray, samples: FloatArray, errors: FloatArray, *, pmin: int,
             pmax: int, form: Form = "power", weights: FloatArray | None = None) -> AmefModel:
    """Least-squares α_ij of AMEF(pmin, pmax) to mean errors at grid points (κ, N)."""
    terms = tuple(_terms(pmin, pmax))
    model = AmefModel(pmin, pmax, form, terms, np.zeros(len(terms)))
    a = model.design(hidden, samples)
    y = np.asarray(errors, dtype=float).ravel()
    w = np.ones_like(y) if weights is None else np.asarray(weights, dtype=float).ravel()
    scale = np.max(np.abs(a), axis=0)  # columns of very different size: condition first
    coefficients = np.linalg.lstsq(a / scale * w[:, None], y * w, rcond=None)[0] / scale
    return AmefModel(pmin, pmax, form, terms, coefficients)


def choose_orders(hidden: FloatArray, samples: FloatArray, errors: FloatArray, *,
                  form: Form = "power", orders: range = range(1, 6)
                  ) -> tuple[AmefModel, dict[tuple[int, int], float]]:
    """The AMEF(pmin, pmax) that predicts left-out grid points best (leave-one-out RMS
    error), refitted on all points; and the score of every pair tried."""
    hidden, samples, errors = (np.asarray(v, dtype=float).ravel()
                               for v in (hidden, samples, errors))
    scores: dict[tuple[int, int], float] = {}
    for pmin, pmax in itertools.combinations_with_replacement(orders, 2):
        if len(_terms(pmin, pmax)) >= len(errors) - 1:
            continue  # as many terms as points: no test of the fit left
        residuals = []
        for k in range(len(errors)):
            keep = np.arange(len(errors)) != k
            model = fit_amef(hidden[keep], samples[keep], errors[keep], pmin=pmin,
                             pmax=pmax, form=form)
            residuals.append(float(model(hidden[k], samples[k])) - errors[k])
        scores[(pmin, pmax)] = math.sqrt(float(np.mean(np.square(residuals))))
    if not scores:
        raise ValueError(f"{len(errors)} grid points are too few for any AMEF fit")
    pmin, pmax = min(scores, key=scores.__getitem__)
    return fit_amef(hidden, samples, errors, pmin=pmin, pmax=pmax, form=form), scores


def minimal_resources(model: AmefModel, accuracy: float, *,
                      hidden_range: tuple[float, float] = (1.0, 200.0),
                      samples_range: tuple[float, float] = (1.0, 1e9)
                      ) -> tuple[float, float] | None:
    """The (κ, N) of least κ·N with ε(κ, N) = ``accuracy``: on the contour, where
    κ·∂ε/∂κ = N·∂ε/∂N. Only points where ε falls with both κ and N count (outside the
    fitted grid an inverse-power model can turn); None when the model does not reach the
    accuracy within the ranges."""

    def samples_for(hidden: float) -> float | None:
        """N on the contour at κ, if ε falls there with N and κ."""
        low, high = samples_range
        f_low, f_high = float(model(hidden, low)) - accuracy, float(model(hidden, high)) - accuracy
        if f_low * f_high > 0:
            return None
        n = float(brentq(lambda n: float(model(hidden, n)) - accuracy, low, high, xtol=1e-6))
        d_k, d_n = model.gradient(hidden, n)
        return n if d_k < 0 and d_n < 0 else None

    best: tuple[float, float] | None = None
    for hidden in np.geomspace(*hidden_range, 400):
        n = samples_for(float(hidden))
        if n is not None and (best is None or hidden * n < best[0] * best[1]):
            best = (float(hidden), n)
    if best is None:
        return None
    # refine: κ·∂ε/∂κ − N·∂ε/∂N changes sign at the optimum along the contour
    def balance(hidden: float) -> float:
        n = samples_for(hidden)
        if n is None:
            return math.nan
        d_k, d_n = model.gradient(hidden, n)
        return hidden * d_k - n * d_n

    k0 = best[0]
    low, high = max(hidden_range[0], k0 / 1.1), min(hidden_range[1], k0 * 1.1)
    b_low, b_high = balance(low), balance(high)
    if math.isfinite(b_low) and math.isfinite(b_high) and b_low * b_high < 0:
        try:
            k0 = brentq(balance, low, high, xtol=1e-6)
        except (ValueError, RuntimeError):  # the contour left the model's sensible part
            return best
        n0 = samples_for(k0)
        if n0 is not None:
            return k0, n0
    return best


@dataclass(frozen=True)
class SizingGrid:
    """Errors of networks over a grid: ``learning`` and ``generalisation`` (κ, N) means of
    the RMS output error over ``repeats`` Monte-Carlo runs, and their standard deviations."""

    hidden: FloatArray
    samples: FloatArray
    learning: FloatArray
    generalisation: FloatArray
    generalisation_sd: FloatArray


def size_grid(x: FloatArray, y: FloatArray, rng: np.random.Generator, *,
              hidden: tuple[int, ...], samples: tuple[int, ...], repeats: int,
              validation: int, evaluations: int = 300,
              progress: Callable[[], object] | None = None,
              run_all: TrainAll | None = None) -> SizingGrid:
    """Train a network for every (κ, N) and repeat: N random samples to learn from (Polak-
    Ribière CG, ``evaluations`` error evaluations), ``validation`` others to test on;
    inputs and outputs standardised on the learning samples. ``progress()`` is called
    after every network trained.

    Every training's samples and initial weights are drawn from ``rng`` first, in a fixed
    order, so the grid is the same however the trainings run: here one after another, or
    through ``run_all(train_network, items)`` (e.g. the sweep engine's ``map_tasks`` on a
    Dask cluster), which returns ``[train_network(*item) for item in items]``.
    """
    from handeye_controllers.learning.network import Network

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if max(samples) + validation > len(x):
        raise ValueError(f"{len(x)} samples: too few for N = {max(samples)} plus "
                         f"{validation} to validate on")
    items = []
    for k in hidden:
        net = Network(x.shape[1], k, y.shape[1])
        for n in samples:
            for _ in range(repeats):
                order = rng.permutation(len(x))
                items.append((x, y, k, order[:n], order[n:n + validation],
                              net.initial_weights(rng), evaluations))
    if run_all is None:
        results = []
        for item in items:
            results.append(train_network(*item))
            if progress is not None:
                progress()
    else:
        results = run_all(train_network, items)
    errors = np.array(results, dtype=float).reshape(len(hidden), len(samples), repeats, 2)
    return SizingGrid(np.array(hidden, float), np.array(samples, float),
                      errors[..., 0].mean(axis=2), errors[..., 1].mean(axis=2),
                      errors[..., 1].std(axis=2))


def train_network(x: FloatArray, y: FloatArray, hidden: int, learn: np.ndarray,
                  test: np.ndarray, initial: FloatArray, evaluations: int
                  ) -> tuple[float, float]:
    """RMS output errors (learning, test) of a network of ``hidden`` units trained on the
    rows ``learn`` of (x, y) from ``initial`` weights, tested on the rows ``test``."""
    from handeye_controllers.learning.network import Network
    from handeye_controllers.learning.optimizers import minimize

    net = Network(x.shape[1], hidden, y.shape[1])
    mx, sx = x[learn].mean(0), x[learn].std(0) + 1e-12
    my, sy = y[learn].mean(0), y[learn].std(0) + 1e-12
    fun = partial(net.error_and_gradient, x=(x[learn] - mx) / sx, y=(y[learn] - my) / sy)
    w = minimize(fun, initial, "cg", max_evaluations=evaluations).weights

    def rms(rows: np.ndarray) -> float:
        predicted = net.forward(w, (x[rows] - mx) / sx) * sy + my
        return float(np.sqrt(np.mean((predicted - y[rows]) ** 2)))

    return rms(learn), rms(test)
