"""Declared signals: what a plug-in publishes each tick, with its unit, shape and meaning.

Every controller, task and perceiver declares its signals up front (``signals()``); the
recorder writes the log's columns from those declarations, ``log.columns.json`` keeps
them, and :func:`handeye_hal.recording.load_log` gives every signal back as an array of
its declared shape. A vector is one signal, recorded in one column per entry.

>>> s = Signal("error", "rad", "θd − θ per joint", shape=(2,), labels=("j1", "j2"))
>>> s.columns("ctrl.error")
('ctrl.error.j1', 'ctrl.error.j2')
>>> Signal("phase", "1", "what the controller does", levels=("calibrate", "track")).level("track")
1
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["Signal", "SignalError", "check_values", "qualified"]

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


class SignalError(ValueError):
    """A plug-in published a value that does not match its declaration (a bug in it)."""


@dataclass(frozen=True)
class Signal:
    """One declared signal.

    Attributes
    ----------
    name : str
        Dotted identifier, unique among the plug-in's signals (``"error"``,
        ``"centre"``); the runner prefixes its owner (``ctrl.``, ``task.``,
        ``features.<label>.``, ``truth.``).
    unit : str
        SI unit (``"rad"``, ``"m/s"``, ``"Pa"``, ``"px"``); ``"1"`` for a count, a flag or
        a dimensionless ratio.
    description : str
        One line: what it means.
    shape : tuple of int
        ``()`` for a scalar, ``(n,)`` for a vector.
    labels : tuple of str
        Names of a vector's entries (joint names, ``("x", "y")``); default ``0 … n−1``.
    levels : tuple of str
        For an enumerated scalar: the value ``i`` means ``levels[i]``. Readers compare
        names (:meth:`level`), never private integers.
    """

    name: str
    unit: str
    description: str
    shape: tuple[int, ...] = ()
    labels: tuple[str, ...] = ()
    levels: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise SignalError(f"signal name {self.name!r} is not a dotted identifier")
        object.__setattr__(self, "shape", tuple(int(n) for n in self.shape))
        if any(n < 1 for n in self.shape):
            raise SignalError(f"signal {self.name!r}: shape {self.shape} has an empty axis")
        object.__setattr__(self, "labels", tuple(self.labels))
        object.__setattr__(self, "levels", tuple(self.levels))
        if self.labels and (len(self.shape) != 1 or len(self.labels) != self.shape[0]):
            raise SignalError(f"signal {self.name!r}: {len(self.labels)} labels for shape "
                              f"{self.shape}")
        if self.levels and self.shape:
            raise SignalError(f"signal {self.name!r}: only scalars can have levels")

    @property
    def size(self) -> int:
        """Number of columns the signal takes."""
        return math.prod(self.shape)

    def columns(self, qualified_name: str | None = None) -> tuple[str, ...]:
        """Column names in the log: the name, or ``name.<label>`` per entry."""
        base = qualified_name or self.name
        if not self.shape:
            return (base,)
        labels = self.labels or tuple(str(i) for i in range(self.size))
        return tuple(f"{base}.{label}" for label in labels)

    def level(self, name: str) -> int:
        """The value that stands for the level ``name`` of an enumerated signal."""
        try:
            return self.levels.index(name)
        except ValueError:
            raise SignalError(f"signal {self.name!r} has no level {name!r} (levels: "
                              f"{', '.join(self.levels) or 'none'})") from None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "unit": self.unit,
                               "description": self.description, "shape": list(self.shape)}
        if self.labels:
            out["labels"] = list(self.labels)
        if self.levels:
            out["levels"] = list(self.levels)
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Signal:
        return cls(name=str(data["name"]), unit=str(data["unit"]),
                   description=str(data.get("description", "")),
                   shape=tuple(data.get("shape", ())), labels=tuple(data.get("labels", ())),
                   levels=tuple(data.get("levels", ())))


def qualified(prefix: str, signals: Iterable[Signal]) -> tuple[Signal, ...]:
    """The signals renamed ``<prefix>.<name>`` (e.g. ``ctrl.error``)."""
    return tuple(replace(s, name=f"{prefix}.{s.name}") for s in signals)


def check_values(owner: str, signals: Iterable[Signal], values: Mapping[str, Any]
                 ) -> dict[str, FloatArray]:
    """Check one tick's ``values`` against ``signals``; return them as float arrays.

    Raises
    ------
    SignalError
        A declared signal is missing, an undeclared one is present, or a shape differs.
        The message names the owner (the plug-in) and the signal.
    """
    declared = {s.name: s for s in signals}
    extra = sorted(set(values) - set(declared))
    if extra:
        raise SignalError(f"{owner} published undeclared signals {extra}; declare them in "
                          f"signals() (declared: {', '.join(declared) or 'none'})")
    out: dict[str, FloatArray] = {}
    for name, signal in declared.items():
        if name not in values:
            raise SignalError(f"{owner} did not publish its declared signal {name!r} this "
                              "tick (publish NaN when there is no value)")
        array = np.asarray(values[name], dtype=float)
        if array.shape != signal.shape:
            raise SignalError(f"{owner} published {name!r} with shape {array.shape}, "
                              f"declared {signal.shape}")
        out[name] = array
    return out
