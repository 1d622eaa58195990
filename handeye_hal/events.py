"""Scenario ``[[events]]``: changes to a simulated plant at given times, checked up front.

Each event names quantities the plant declares adjustable (``Plant.adjustable``, with unit
and range); names, unit suffixes and ranges are checked when the scenario is read, so a
run never stops half-way for a typo in its last event.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from handeye_hal.errors import ConfigError
from handeye_hal.params import bind_parameters
from handeye_hal.plant import Plant, check_adjustment
from handeye_hal.units import Seconds, split_unit

__all__ = ["Event", "parse_events"]


@dataclass(frozen=True)
class Event:
    """A change to the plant during a run: at time ``at`` [s], ``plant.adjust(k, v)``."""

    at: float
    changes: Mapping[str, float]


def _event(*, at: Seconds, set: dict[str, float]) -> None:
    """Schema of one ``[[events]]`` table: ``at`` [s] and a table of plant quantities."""


def parse_events(raw: Any, duration: float, plant: type[Plant] | None) -> tuple[Event, ...]:
    """``[[events]]``: names and values checked against the plant's ``adjustable``
    quantities (units and ranges) before anything runs."""
    if not isinstance(raw, list):
        raise ConfigError("expected an array of tables ([[events]])", path="events")
    events = []
    for i, table in enumerate(raw):
        path = f"events[{i}]"
        if not isinstance(table, Mapping):
            raise ConfigError("expected a table", path=path)
        if plant is None:
            raise ConfigError("events change a simulated plant; this scenario has none",
                              path=path)
        bound = bind_parameters(_event, table, path=path)
        if not 0 <= bound["at"] <= duration:
            raise ConfigError(f"must be in [0, duration] s, got {bound['at']}", path=f"{path}.at")
        changes = {}
        later = bool(getattr(plant, "described_at_connection", False))  # a served plant
        for key, value in bound["set"].items():
            where = f"{path}.set.{key}"
            name, factor, unit = (key, None, None) if key in plant.adjustable or \
                (later and split_unit(key)[1] is None) else split_unit(key)
            quantity = plant.adjustable.get(name)
            if quantity is not None and factor is not None and unit != quantity.unit:
                raise ConfigError(f"the suffix gives {unit}, but {name!r} is in "
                                  f"{quantity.unit}", path=where)
            if isinstance(value, bool):  # a flag (unit 1, 0 to 1) may be switched by one
                if quantity is None or quantity.unit != "1" or \
                        (quantity.low, quantity.high) != (0.0, 1.0):
                    unit_of = f" in {quantity.unit}" if quantity is not None else ""
                    raise ConfigError(f"expected a number{unit_of}, got boolean "
                                      f"{str(value).lower()}", path=where)
                value = float(value)
            if not isinstance(value, (int, float)):
                raise ConfigError(f"expected a number, got {value!r}", path=where)
            value = float(value) * (factor or 1.0)
            if not later:  # else checked against the connected plant (rig.build)
                try:
                    check_adjustment(plant.__name__, plant.adjustable, name, value)
                except ConfigError as exc:
                    raise exc.at(where) from exc
            changes[name] = value
        events.append(Event(at=bound["at"], changes=MappingProxyType(changes)))
    return tuple(sorted(events, key=lambda e: e.at))
