"""A numpy generator's state as a float array, so plant snapshots stay plain arrays."""

from __future__ import annotations

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["rng_from_words", "rng_words"]


def rng_words(rng: np.random.Generator) -> FloatArray:
    """The generator's PCG64 state as 32-bit words in a float array (exact in float64)."""
    state = rng.bit_generator.state
    numbers = [state["state"]["state"], state["state"]["inc"]]
    words = [(x >> (32 * k)) & 0xFFFFFFFF for x in numbers for k in range(4)]
    words += [state["has_uint32"], state["uinteger"]]
    return np.array(words, dtype=float)


def rng_from_words(words: FloatArray) -> np.random.Generator:
    w = [int(x) for x in words]
    value = [sum(w[i * 4 + k] << (32 * k) for k in range(4)) for i in range(2)]
    rng = np.random.default_rng()
    rng.bit_generator.state = {"bit_generator": "PCG64",
                               "state": {"state": value[0], "inc": value[1]},
                               "has_uint32": w[8], "uinteger": w[9]}
    return rng
