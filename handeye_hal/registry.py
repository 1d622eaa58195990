"""Plug-in registry over entry-point groups.

Entry points are read lazily on the first lookup of a group, and a plug-in's module is
imported only when that plug-in is loaded, so a broken optional plug-in cannot break the
core. Duplicate names in one group are an error. Anywhere a name is accepted, a plain
``"module:Class"`` reference works too.

>>> registry = Registry()
>>> registry.groups()
('plants', 'controllers', 'drivers', 'tasks', 'perceivers')
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata
import inspect
from dataclasses import dataclass
from typing import Any

from handeye_hal.errors import (
    DuplicatePluginError,
    MissingDependencyError,
    PluginLoadError,
    PluginNotFoundError,
)

__all__ = ["GROUPS", "PluginInfo", "Registry", "default_registry"]

GROUPS: dict[str, str] = {
    "plants": "handeye_hal.plants",
    "controllers": "handeye_hal.controllers",
    "drivers": "handeye_hal.drivers",
    "tasks": "handeye_hal.tasks",
    "perceivers": "handeye_hal.perceivers",
}
"""Kinds of plug-in and their entry-point groups."""

# Optional dependencies that plug-ins import, and the extra that installs each.
_EXTRAS: dict[str, str] = {
    "exudyn": "handeye-plants[softarm]",
    "pymunk": "handeye-plants[scene]",
    "cv2": "handeye-plants[oscar] or handeye-controllers[vision]",
    "can": "handeye-drivers",
    "canopen": "handeye-drivers",
    "filterpy": "handeye-controllers[tracking]",
    "pythonfmu": "handeye-plants[fmu]",
    "fmpy": "handeye-plants[fmu]",
    "handeye_perception": "handeye-perception",
}


@dataclass(frozen=True)
class PluginInfo:
    """One registered plug-in: its name, kind, ``module:attr`` target and distribution."""

    name: str
    kind: str
    target: str
    distribution: str


class Registry:
    """Looks up plug-ins by kind (``"plants"``, ``"controllers"``, ...) and name."""

    def __init__(self) -> None:
        self._cache: dict[str, dict[str, PluginInfo]] = {}

    def groups(self) -> tuple[str, ...]:
        return tuple(GROUPS)

    def plugins(self, kind: str) -> dict[str, PluginInfo]:
        """Return every plug-in of ``kind`` by name (reads entry points once)."""
        if kind not in GROUPS:
            raise PluginNotFoundError(
                f"unknown plug-in kind {kind!r}; expected one of {', '.join(GROUPS)}"
            )
        if kind not in self._cache:
            self._cache[kind] = _read_group(kind)
        return self._cache[kind]

    def info(self, kind: str, name: str) -> PluginInfo:
        """Return the registration of ``name``, suggesting the closest name when unknown."""
        if ":" in name:
            return PluginInfo(name=name, kind=kind, target=name, distribution="(module:Class)")
        plugins = self.plugins(kind)
        if name not in plugins:
            close = difflib.get_close_matches(name, list(plugins), n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            known = ", ".join(sorted(plugins)) or "none are installed"
            raise PluginNotFoundError(
                f"no {kind[:-1]} named {name!r}{hint} (registered: {known}); "
                "`handeye list` shows every plug-in"
            )
        return plugins[name]

    def load(self, kind: str, name: str) -> Any:
        """Import and return the class registered as ``name``.

        Only a class implementing the kind's interface (a :class:`~handeye_hal.Plant`,
        :class:`~handeye_hal.Controller`, ...) is returned: a ``module:Class`` reference
        to anything else (``os:abort``) is refused before anything is called.
        """
        target = _import_target(self.info(kind, name).target, name)
        base = _interface(kind)
        if not (inspect.isclass(target) and issubclass(target, base)):
            raise PluginLoadError(
                f"{name!r} is {_describe(target)}, not a {base.__name__} class; a {kind[:-1]} "
                f"must be a subclass of handeye_hal.{base.__name__}")
        return target

    def find_kind(self, name: str) -> list[PluginInfo]:
        """Return the registrations of ``name`` in every kind (for ``handeye check``)."""
        return [self.plugins(kind)[name] for kind in GROUPS if name in self.plugins(kind)]


def _interface(kind: str) -> type:
    """The interface every plug-in of ``kind`` implements (imported late: no cycles)."""
    from handeye_hal.controller import Controller
    from handeye_hal.driver import Driver
    from handeye_hal.perception import Perceiver
    from handeye_hal.plant import Plant
    from handeye_hal.task import Task

    return {"plants": Plant, "controllers": Controller, "drivers": Driver, "tasks": Task,
            "perceivers": Perceiver}[kind]


def _describe(target: Any) -> str:
    if inspect.isclass(target):
        return f"the class {target.__module__}.{target.__qualname__}"
    return f"a {type(target).__name__}"


def _read_group(kind: str) -> dict[str, PluginInfo]:
    found: dict[str, PluginInfo] = {}
    for ep in importlib.metadata.entry_points(group=GROUPS[kind]):
        dist = ep.dist.name if ep.dist is not None else "(unknown distribution)"
        info = PluginInfo(name=ep.name, kind=kind, target=ep.value, distribution=dist)
        previous = found.get(ep.name)
        if previous is not None and previous.target != info.target:
            raise DuplicatePluginError(
                f"{kind[:-1]} name {ep.name!r} is registered twice: {previous.target} "
                f"(by {previous.distribution}) and {info.target} (by {dist}); uninstall one "
                "or rename its entry point"
            )
        found[ep.name] = info
    return found


def _import_target(target: str, name: str) -> Any:
    module_name, _, attr = target.partition(":")
    if not module_name or not attr:
        raise PluginNotFoundError(f"{target!r} is not of the form 'module:Class'")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        missing = (exc.name or "").split(".")[0]
        if missing in _EXTRAS:
            raise MissingDependencyError(
                f"plug-in {name!r} needs the optional package {missing!r}; "
                f"install it with: pip install '{_EXTRAS[missing]}'"
            ) from exc
        if missing == module_name.split(".")[0]:
            raise PluginNotFoundError(f"module {module_name!r} of {target!r} not found") from exc
        raise PluginLoadError(f"importing plug-in {name!r} ({target}) failed: {exc}") from exc
    except Exception as exc:  # a plug-in's own bug must not look like ours
        raise PluginLoadError(f"importing plug-in {name!r} ({target}) failed: {exc}") from exc
    try:
        obj = module
        for part in attr.split("."):
            obj = getattr(obj, part)
    except AttributeError as exc:
        raise PluginNotFoundError(f"{module_name!r} has no attribute {attr!r}") from exc
    return obj


default_registry = Registry()
"""The process-wide registry used by the runner and the CLI."""
