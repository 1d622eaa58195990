"""Small helpers that turn inputs into checked float64 arrays (never ``assert``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["FloatArray", "as_vector", "frozen_array"]


def as_vector(value: Any, length: int, name: str, *, finite: bool = True) -> FloatArray:
    """Return ``value`` as a float64 vector of shape ``(length,)``.

    Raises
    ------
    ValueError
        If the shape differs (expected and actual shape are named) or, with ``finite``,
        if an entry is NaN or infinite.

    >>> as_vector([1, 2], 2, "q")
    array([1., 2.])
    >>> as_vector([1, 2, 3], 2, "q")
    Traceback (most recent call last):
    ...
    ValueError: q: expected shape (2,), got (3,)
    """
    array = np.asarray(value, dtype=float)
    if array.shape != (length,):
        raise ValueError(f"{name}: expected shape ({length},), got {array.shape}")
    if finite and not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: expected finite values, got {array.tolist()}")
    return array


def frozen_array(value: Any, shape: Sequence[int] | None = None, name: str = "array") -> FloatArray:
    """Copy ``value`` to a read-only float64 array, optionally checking its shape."""
    array = np.array(value, dtype=float)
    if shape is not None and array.shape != tuple(shape):
        raise ValueError(f"{name}: expected shape {tuple(shape)}, got {array.shape}")
    array.setflags(write=False)
    return array
