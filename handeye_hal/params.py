"""Bind a table of configuration values to a plug-in's keyword-only parameters.

A plug-in declares its parameters as keyword-only constructor arguments with type
annotations and defaults; that signature *is* its schema. Values are checked against the
annotations, unit suffixes are converted to SI, unknown keys are errors that suggest the
closest name, and every message names the key path.

>>> from handeye_hal.units import Seconds
>>> def make(*, gain: float = 1.0, period: Seconds) -> None: ...
>>> bind_parameters(make, {"period_ms": 20}, path="controller")
{'period': 0.02, 'gain': 1.0}
>>> bind_parameters(make, {"period_deg": 20}, path="controller")
Traceback (most recent call last):
...
handeye_hal.errors.ConfigError: controller.period_deg: the suffix gives rad, but 'period' is in s; give 'period' in s or a suffix that converts to s (_min, _ms, _us)
>>> bind_parameters(make, {"gian": 2, "period": 1}, path="controller")
Traceback (most recent call last):
...
handeye_hal.errors.ConfigError: controller.gian: unknown key; did you mean 'gain'? (accepted: gain, period)
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import inspect
import math
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from handeye_hal.errors import ConfigError
from handeye_hal.units import UNIT_SUFFIXES, declared_unit, split_unit

__all__ = ["bind_parameters", "parameter_specs"]

_MISSING = inspect.Parameter.empty


def parameter_specs(factory: Callable[..., Any]) -> dict[str, inspect.Parameter]:
    """Return the keyword-only parameters of ``factory`` (a class or a function) by name.

    For a parameter group (a dataclass declared ``kw_only=True``) these are its fields.
    """
    target = factory.__init__ if inspect.isclass(factory) else factory
    signature = inspect.signature(target)
    return {
        name: p for name, p in signature.parameters.items() if p.kind is p.KEYWORD_ONLY
    }


def _type_hints(factory: Callable[..., Any]) -> dict[str, Any]:
    target = factory.__init__ if inspect.isclass(factory) else factory
    try:
        return typing.get_type_hints(target, include_extras=True)
    except Exception:  # unresolvable annotations: fall back to no checking
        return {}


def bind_parameters(
    factory: Callable[..., Any], values: Mapping[str, Any], *, path: str
) -> dict[str, Any]:
    """Check ``values`` against ``factory``'s keyword-only parameters; return SI kwargs.

    Defaults fill the parameters not given, so the result is the complete, resolved set.

    Raises
    ------
    ConfigError
        Unknown key, wrong type, a value given twice (with and without a unit suffix), or a
        required parameter missing. The message names ``path.key``.
    """
    specs = parameter_specs(factory)
    hints = _type_hints(factory)
    bound: dict[str, Any] = {}
    source: dict[str, str] = {}
    for key, value in values.items():
        name, factor, unit = (key, None, None) if key in specs else split_unit(key)
        if name not in specs:
            close = difflib.get_close_matches(name, list(specs), n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            accepted = ", ".join(specs) or "none"
            raise ConfigError(f"unknown key{hint} (accepted: {accepted})", path=f"{path}.{key}")
        annotation = hints.get(name, Any)
        if factor is not None:
            _check_suffix(name, key, unit, declared_unit(annotation), path)
        if name in bound:
            raise ConfigError(
                f"given twice, as {source[name]!r} and {key!r}; keep one", path=f"{path}.{key}"
            )
        converted = coerce(value, annotation, f"{path}.{key}")
        if factor is not None:
            converted = _scale(converted, factor, f"{path}.{key}")
        bound[name] = converted
        source[name] = key
    for name, spec in specs.items():
        if name not in bound:
            if spec.default is _MISSING:
                raise ConfigError("required key is missing", path=f"{path}.{name}")
            bound[name] = spec.default
    return bound


def _check_suffix(name: str, key: str, suffix_unit: str | None, unit: str | None,
                  path: str) -> None:
    """A unit suffix must convert to the parameter's declared unit."""
    if unit == suffix_unit:
        return
    fits = sorted(s for s, (_, u) in UNIT_SUFFIXES.items() if u == unit)
    if unit is None:
        raise ConfigError(f"{name!r} has no unit, so it takes no unit suffix; give it as "
                          f"{name!r}", path=f"{path}.{key}")
    hint = f" or a suffix that converts to {unit} ({', '.join('_' + s for s in fits)})" \
        if fits else ""
    raise ConfigError(f"the suffix gives {suffix_unit}, but {name!r} is in {unit}; give "
                      f"{name!r} in {unit}{hint}", path=f"{path}.{key}")


def coerce(value: Any, annotation: Any, path: str) -> Any:
    """Return ``value`` checked against (and lightly converted to) ``annotation``."""
    if annotation is Any or annotation is inspect.Parameter.empty:
        return value
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        return coerce(value, args[0], path)
    if dataclasses.is_dataclass(annotation) and inspect.isclass(annotation):
        return _group(value, annotation, path)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        errors = []
        for option in options:
            try:
                return coerce(value, option, path)
            except ConfigError as exc:
                errors.append(exc)
        if len(errors) == 1:  # X | None: the error of X, with its own key path
            raise errors[0]
        raise ConfigError(" or ".join(e.detail for e in errors), path=path)
    if origin is typing.Literal:
        if value not in args:
            choices = ", ".join(repr(a) for a in args)
            raise ConfigError(f"expected one of {choices}, got {value!r}", path=path)
        return value
    if origin in (tuple, list, Sequence) or annotation in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"expected an array, got {_describe(value)}", path=path)
        item_type = args[0] if args else Any
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ConfigError(
                    f"expected an array of {len(args)} values, got {len(value)}", path=path
                )
            return tuple(coerce(v, a, f"{path}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
        return tuple(coerce(v, item_type, f"{path}[{i}]") for i, v in enumerate(value))
    if origin in (dict, Mapping) or annotation in (dict, Mapping):
        if not isinstance(value, Mapping):
            raise ConfigError(f"expected a table, got {_describe(value)}", path=path)
        return dict(value)
    if inspect.isclass(annotation) and issubclass(annotation, enum.Enum):
        try:
            return annotation(value)
        except ValueError:
            choices = ", ".join(repr(m.value) for m in annotation)
            raise ConfigError(f"expected one of {choices}, got {value!r}", path=path) from None
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"expected a number, got {_describe(value)}", path=path)
        if not math.isfinite(value):
            raise ConfigError(f"expected a finite number, got {value!r}", path=path)
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"expected an integer, got {_describe(value)}", path=path)
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"expected true or false, got {_describe(value)}", path=path)
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"expected a string, got {_describe(value)}", path=path)
        return value
    return value


def _group(value: Any, group: type, path: str) -> Any:
    """A parameter group: a table bound to the fields of a keyword-only dataclass."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"expected a table of {group.__name__} parameters, got "
                          f"{_describe(value)}", path=path)
    bound = bind_parameters(group, value, path=path)
    try:
        return group(**bound)
    except ConfigError as exc:
        raise exc.at(path) from exc
    except (ValueError, TypeError) as exc:
        raise ConfigError(str(exc), path=path) from exc


def _scale(value: Any, factor: float, path: str) -> Any:
    if isinstance(value, float):
        return value * factor
    if isinstance(value, tuple) and all(isinstance(v, float) for v in value):
        return tuple(v * factor for v in value)
    raise ConfigError("a unit suffix needs a real-valued parameter", path=path)


def _describe(value: Any) -> str:
    kind = {str: "string", bool: "boolean", int: "integer", float: "number", list: "array",
            dict: "table"}.get(type(value), type(value).__name__)
    return f"{kind} {value!r}"
