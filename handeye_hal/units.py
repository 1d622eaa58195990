"""Units of parameters, and the suffixes scenario files may use to give them in other units.

A plug-in declares a parameter's SI unit in its annotation (``period: Seconds``, or
``Annotated[float, Unit("Pa/rad")]``). A key without a suffix is SI. A key
``<name>_<suffix>`` sets the parameter ``<name>`` after multiplying by the suffix's
factor, as cantools' ``raw_to_scaled`` converts at the edge: ``amplitude_deg = 30`` sets
``amplitude`` to 0.5236 rad. The suffix must convert to the parameter's own unit:
``amplitude_ms`` is refused for an angle.

>>> split_unit("amplitude_deg")
('amplitude', 0.017453292519943295, 'rad')
>>> split_unit("period")
('period', None, None)
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass
from typing import Annotated, Any

__all__ = [
    "UNIT_SUFFIXES", "Hertz", "Kilograms", "KilogramsPerSecond", "Meters", "MetersPerSecond",
    "MetersPerSecond2", "Pascals", "Radians", "RadiansPerSecond", "RadiansPerSecond2",
    "Seconds", "Unit", "declared_unit", "split_unit",
]


@dataclass(frozen=True)
class Unit:
    """The SI unit of a parameter, in its annotation: ``Annotated[float, Unit("s")]``."""

    symbol: str


Seconds = Annotated[float, Unit("s")]
Radians = Annotated[float, Unit("rad")]
RadiansPerSecond = Annotated[float, Unit("rad/s")]
RadiansPerSecond2 = Annotated[float, Unit("rad/s^2")]
Meters = Annotated[float, Unit("m")]
MetersPerSecond = Annotated[float, Unit("m/s")]
MetersPerSecond2 = Annotated[float, Unit("m/s^2")]
Pascals = Annotated[float, Unit("Pa")]
Kilograms = Annotated[float, Unit("kg")]
KilogramsPerSecond = Annotated[float, Unit("kg/s")]
Hertz = Annotated[float, Unit("Hz")]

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
    "g_s": (1e-3, "kg/s"),
    "khz": (1e3, "Hz"),
    "kbit_s": (1e3, "bit/s"),
}

# Longest suffixes first, so "speed_deg_s" is read as deg/s and not as "speed_deg" + "s".
_BY_LENGTH = sorted(UNIT_SUFFIXES, key=len, reverse=True)


def split_unit(key: str) -> tuple[str, float | None, str | None]:
    """Split ``key`` into (parameter name, factor to SI, SI unit); (key, None, None)
    when it has no suffix."""
    lowered = key.lower()
    for suffix in _BY_LENGTH:
        ending = "_" + suffix
        if lowered.endswith(ending) and len(key) > len(ending):
            factor, unit = UNIT_SUFFIXES[suffix]
            return key[: -len(ending)], factor, unit
    return key, None, None


def declared_unit(annotation: Any) -> str | None:
    """The unit a parameter's annotation declares (also inside ``X | None``), or None."""
    if typing.get_origin(annotation) is Annotated:
        for extra in typing.get_args(annotation)[1:]:
            if isinstance(extra, Unit):
                return extra.symbol
        return None
    for option in typing.get_args(annotation):  # Optional[Annotated[...]] and unions
        unit = declared_unit(option)
        if unit is not None:
            return unit
    return None
