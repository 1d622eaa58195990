"""Unit suffixes accepted in scenario files, converted to SI at load time.

A key without a suffix is SI. A key ``<name>_<suffix>`` sets the parameter ``<name>``
after multiplying by the suffix's factor, as cantools' ``raw_to_scaled`` converts at the
edge: ``amplitude_deg = 30`` sets ``amplitude`` to 0.5236 rad.

>>> split_unit("amplitude_deg")
('amplitude', 0.017453292519943295)
>>> split_unit("period")
('period', None)
"""

from __future__ import annotations

import math

__all__ = ["UNIT_SUFFIXES", "split_unit"]

UNIT_SUFFIXES: dict[str, tuple[float, str]] = {
    # suffix: (factor to SI, SI unit)
    "deg": (math.pi / 180.0, "rad"),
    "deg_s": (math.pi / 180.0, "rad/s"),
    "deg_s2": (math.pi / 180.0, "rad/s^2"),
    "rpm": (2.0 * math.pi / 60.0, "rad/s"),
    "ms": (1e-3, "s"),
    "us": (1e-6, "s"),
    "min": (60.0, "s"),
    "mm": (1e-3, "m"),
    "cm": (1e-2, "m"),
    "mm_s": (1e-3, "m/s"),
    "cm_s": (1e-2, "m/s"),
    "kpa": (1e3, "Pa"),
    "mpa": (1e6, "Pa"),
    "bar": (1e5, "Pa"),
    "mbar": (1e2, "Pa"),
    "g": (1e-3, "kg"),
    "khz": (1e3, "Hz"),
    "kbit_s": (1e3, "bit/s"),
}

# Longest suffixes first, so "speed_deg_s" is read as deg/s and not as "speed_deg" + "s".
_BY_LENGTH = sorted(UNIT_SUFFIXES, key=len, reverse=True)


def split_unit(key: str) -> tuple[str, float | None]:
    """Split ``key`` into (parameter name, factor to SI); factor None when no suffix."""
    lowered = key.lower()
    for suffix in _BY_LENGTH:
        ending = "_" + suffix
        if lowered.endswith(ending) and len(key) > len(ending):
            return key[: -len(ending)], UNIT_SUFFIXES[suffix][0]
    return key, None
