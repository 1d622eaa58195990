"""A Cholesky factor kept up to date as samples are appended and the oldest removed.

Seed 003, eq. 13-14: with ``L·Lᵀ = K + σn²·I`` over N samples, a new sample x appends a
row ``[lᵀ, l*]`` with ``L·l = k(X, x)`` (forward substitution, O(N²)) and
``l* = sqrt(k(x, x) + σn² − lᵀl)`` (the paper's eq. 14 leaves out σn²; without it the
factor is not that of K + σn²·I). Removing the oldest sample is not the paper's row
permutation (which leaves a non-triangular matrix): with ``L = [[l11, 0], [l21, L22]]``
the factor of the remaining block is that of ``L22·L22ᵀ + l21·l21ᵀ``, a rank-one *update*
of L22 by Givens rotations (stable; no downdate). Both are tested against a fresh
factorisation.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_triangular

from handeye_hal.arrays import FloatArray

__all__ = ["append", "drop_first", "rank_one_update"]

JITTER = 1e-10
"""Floor of a new diagonal element (relative to k(x, x)): round-off never makes it NaN."""


def append(factor: FloatArray, column: FloatArray, corner: float) -> FloatArray:
    """The factor (N+1, N+1) of ``[[A, column], [columnᵀ, corner]]`` from that of A (N, N)."""
    n = factor.shape[0]
    row = solve_triangular(factor, column, lower=True, check_finite=False) if n else \
        np.zeros(0)
    last = corner - float(row @ row)
    grown = np.zeros((n + 1, n + 1))
    grown[:n, :n] = factor
    grown[n, :n] = row
    grown[n, n] = math.sqrt(max(last, JITTER * corner))
    return grown


def rank_one_update(factor: FloatArray, vector: FloatArray) -> FloatArray:
    """The lower factor of ``L·Lᵀ + v·vᵀ`` (Givens rotations, O(N²))."""
    out = factor.copy()
    v = np.array(vector, dtype=float)
    for k in range(out.shape[0]):
        radius = math.hypot(out[k, k], v[k])
        c, s = radius / out[k, k], v[k] / out[k, k]
        out[k, k] = radius
        if k + 1 < out.shape[0]:
            out[k + 1:, k] = (out[k + 1:, k] + s * v[k + 1:]) / c
            v[k + 1:] = c * v[k + 1:] - s * out[k + 1:, k]
    return out


def drop_first(factor: FloatArray) -> FloatArray:
    """The factor (N−1, N−1) of A without its first row and column."""
    return rank_one_update(factor[1:, 1:], factor[1:, 0])
