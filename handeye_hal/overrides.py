"""``--set dotted.key=value`` overrides of scenario data, applied before validation."""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from typing import Any

from handeye_hal.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["apply_overrides"]


def apply_overrides(raw: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Return a copy of ``raw`` with ``"a.b.c=value"`` overrides applied.

    ``value`` is read as a TOML value (``3``, ``0.5``, ``true``, ``"text"``, ``[1, 2]``);
    anything that is not valid TOML is taken as a plain string. Array entries are
    addressed by index: ``drivers.0.channel=vcan0``.

    >>> apply_overrides({"plant": {"joints": 1}}, ["plant.joints=3", "seed=7"])
    {'plant': {'joints': 3}, 'seed': 7}
    """
    data = _deep_copy(raw)
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"override {item!r} is not of the form dotted.key=value")
        if any(c in text for c in "\n\r\x00"):
            raise ConfigError(f"the value of the override {key.strip()!r} holds a line break "
                              "or NUL; give one value per --set")
        try:
            parsed = tomllib.loads(f"v = {text}")
            value = parsed["v"] if list(parsed) == ["v"] else text
        except (tomllib.TOMLDecodeError, RecursionError):
            value = text
        except ValueError as exc:  # an integer of more digits than Python converts (4300)
            raise ConfigError(f"the value of the override {key.strip()!r} is no number a "
                              f"scenario can hold: {exc}") from exc
        parts = key.strip().split(".")
        node: Any = data
        for depth, part in enumerate(parts[:-1]):
            nxt = _child(node, part, ".".join(parts[: depth + 1]))
            node = nxt
        last = parts[-1]
        if isinstance(node, list):
            node[_index(node, last, key)] = value
        else:
            node[last] = value
    return data


def _child(node: Any, part: str, path: str) -> Any:
    if isinstance(node, list):
        return node[_index(node, part, path)]
    if part not in node:
        node[part] = {}
    if not isinstance(node[part], (dict, list)):
        raise ConfigError(f"cannot set a key inside {type(node[part]).__name__}", path=path)
    return node[part]


def _index(node: list[Any], part: str, path: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise ConfigError(f"expected an index below {len(node)}, got {part!r}", path=path)
    return int(part)


def _deep_copy(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _deep_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_deep_copy(v) for v in value]
    return value
