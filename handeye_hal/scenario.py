"""Scenario files: TOML -> validated, frozen :class:`Scenario` with every value in SI.

A scenario names a plant (or drivers), a controller, a task and the perceivers of its
perception stage, each with its parameters beside its ``name``::

    name = "quickstart"
    duration = 10.0          # s
    period_ms = 20           # converted to period = 0.02 s
    seed = 1

    [plant]
    name = "fake-arm"
    joints = 2

    [controller]
    name = "joint-p"

    [task]
    name = "joint-trajectory"
    amplitude_deg = 30

    [perception.object]      # a camera rig's perceivers, by label
    name = "blob"

Plug-in parameters are checked against the plug-in's own signature at load time.
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from handeye_hal.errors import ConfigError, HandeyeError
from handeye_hal.events import Event, parse_events
from handeye_hal.overrides import apply_overrides
from handeye_hal.params import bind_parameters
from handeye_hal.registry import Registry, default_registry
from handeye_hal.units import Seconds

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Event", "PluginConfig", "RecordingConfig", "Scenario", "ShadowConfig",
           "apply_overrides",
           "load_scenario", "parse_scenario"]


@dataclass(frozen=True)
class PluginConfig:
    """A plug-in choice: kind (``"plants"`` ...), name and its bound SI parameters."""

    kind: str
    name: str
    params: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class RecordingConfig:
    """What a run writes.

    Attributes
    ----------
    plots : bool
        Write PNG plots at the end of the run.
    flush_interval : float
        Longest time between asking the OS to put the log on the disk (fsync) [s of wall
        time]; every row reaches the OS as soon as it is recorded.
    mcap : bool
        Also write ``run.mcap`` (signals, camera frames, poses, CAN frames; docs/recording.md).
    live : str
        Also stream ``run.mcap``'s channels live, over the Foxglove WebSocket protocol, on
        this ``HOST:PORT`` (e.g. ``127.0.0.1:8765``; port 0: any free port); empty: no live
        view. Implies ``mcap``.
    """

    plots: bool = True
    flush_interval: float = 0.5
    mcap: bool = False
    live: str = ""


@dataclass(frozen=True)
class ShadowConfig:
    """A rig beside the primary one: it gets every command, every scene change and every
    event the primary gets, and its divergence from the primary is logged and scored.

    Attributes
    ----------
    name : str
        Its label (``shadow.<name>.*`` in the log).
    plant : PluginConfig or None
    drivers : tuple of PluginConfig
        Devices that replace the shadow plant's (or, without a plant, all of them).
    """

    name: str
    plant: PluginConfig | None = None
    drivers: tuple[PluginConfig, ...] = ()


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; every time is in seconds.

    Attributes
    ----------
    name, description : str
    seed : int
        Seeds the plant, the controller and the task.
    duration : float
        Longest simulated time [s]; a task may finish earlier.
    period : float
        Control period [s].
    realtime : bool
        Pace the loop to wall-clock time.
    plant : PluginConfig or None
        None when every device comes from drivers.
    drivers : tuple of PluginConfig
    controller, task : PluginConfig
    recording : RecordingConfig
    events : tuple of Event
        Changes to the plant during the run, in time order.
    perception : mapping of str to PluginConfig
        The perceivers of the perceive stage, by label.
    shadows : tuple of ShadowConfig
        Rigs driven beside the primary one (``[[shadows]]``; docs/rigs.md).
    source : Path or None
        The file the scenario was read from.
    """

    name: str
    duration: float
    period: float
    controller: PluginConfig
    task: PluginConfig
    plant: PluginConfig | None = None
    drivers: tuple[PluginConfig, ...] = ()
    seed: int = 0
    realtime: bool = False
    description: str = ""
    recording: RecordingConfig = RecordingConfig()
    events: tuple[Event, ...] = ()
    perception: Mapping[str, PluginConfig] = field(
        default_factory=lambda: MappingProxyType({}))
    shadows: tuple[ShadowConfig, ...] = ()
    source: Path | None = None

    @property
    def n_ticks(self) -> int:
        return math.floor(self.duration / self.period + 1e-9)

    def to_dict(self) -> dict[str, Any]:
        """Return the resolved scenario as plain TOML-ready data (SI keys, defaults filled)."""
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "duration": self.duration,
            "period": self.period,
            "realtime": self.realtime,
        }
        if self.plant is not None:
            out["plant"] = _plugin_dict(self.plant)
        if self.drivers:
            out["drivers"] = [_plugin_dict(d) for d in self.drivers]
        out["controller"] = _plugin_dict(self.controller)
        out["task"] = _plugin_dict(self.task)
        if self.perception:
            out["perception"] = {label: _plugin_dict(c) for label, c in self.perception.items()}
        out["recording"] = {"plots": self.recording.plots,
                            "flush_interval": self.recording.flush_interval}
        if self.events:
            out["events"] = [{"at": e.at, "set": dict(e.changes)} for e in self.events]
        if self.shadows:
            out["shadows"] = [
                {"name": shadow.name,
                 **({"plant": _plugin_dict(shadow.plant)} if shadow.plant else {}),
                 **({"drivers": [_plugin_dict(d) for d in shadow.drivers]}
                    if shadow.drivers else {})} for shadow in self.shadows]
        return out


def _plugin_dict(config: PluginConfig) -> dict[str, Any]:
    return {"name": config.name, **{k: _plain(v) for k, v in config.params.items()
                                    if _plain(v) is not None}}


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if getattr(value, f.name) is not None}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if hasattr(value, "value") and not isinstance(value, (int, float, str, bool)):
        return value.value  # enums
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _top_level(
    *,
    name: str,
    duration: Seconds,
    period: Seconds,
    seed: int = 0,
    realtime: bool = False,
    description: str = "",
) -> None:
    """Schema of the scenario's top-level keys (plug-in tables are handled apart)."""


def _recording(*, plots: bool = True, flush_interval: Seconds = 0.5, mcap: bool = False,
               live: str = "") -> None:
    """Schema of the ``[recording]`` table."""


_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")
_SECTIONS = ("plant", "drivers", "controller", "task", "recording", "events", "perception",
             "shadows")


def split_address(address: str, path: str) -> tuple[str, int]:
    """``HOST:PORT`` as (host, port), refused in one line unless it is one."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(f"expected HOST:PORT (e.g. 127.0.0.1:8765), got {address!r}",
                          path=path)
    return host, int(port)


def load_scenario(
    path: str | Path,
    overrides: Sequence[str] = (),
    *,
    seed: int | None = None,
    registry: Registry | None = None,
) -> Scenario:
    """Read, override and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    overrides : sequence of str
        ``"dotted.key=value"`` strings applied before validation (``value`` is TOML).
    seed : int, optional
        Replaces the file's seed.

    Raises
    ------
    ConfigError
        The file cannot be read or parsed (line and column given), or any value is wrong.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read scenario {str(path)!r}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}); scenario files are "
                          "UTF-8 TOML") from exc
    raw = parse_toml(text, str(path))
    raw = apply_overrides(raw, overrides)
    if seed is not None:
        raw["seed"] = seed
    return parse_scenario(raw, source=path, registry=registry)


MAX_TICKS = 10_000_000
"""Most ticks of one run: the recorder keeps the whole log in memory (10^7 rows of a
hundred columns are 8 GB) and a run beyond it would take days."""


def parse_toml(text: str, where: str) -> dict[str, Any]:
    """TOML text as data; any problem is a :class:`ConfigError` naming ``where``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: malformed TOML: {exc}") from exc
    except ValueError as exc:  # Python's limit on integer digits (4300)
        raise ConfigError(f"{where}: a number TOML cannot hold here: {exc}") from exc
    except RecursionError:
        raise ConfigError(f"{where}: tables or arrays nested too deeply for a scenario") \
            from None


def parse_scenario(
    raw: Mapping[str, Any], *, source: Path | None = None, registry: Registry | None = None
) -> Scenario:
    """Validate already-parsed scenario data (see :func:`load_scenario`)."""
    registry = registry or default_registry
    top = {k: v for k, v in raw.items() if k not in _SECTIONS}
    fields = bind_parameters(_top_level, top, path="scenario")
    if not _NAME.fullmatch(fields["name"]):
        raise ConfigError(f"must be a plain name of letters, digits, '.', '_' and '-' (at "
                          f"most 100, it names the run directory), got {fields['name']!r}",
                          path="scenario.name")
    if fields["duration"] <= 0:
        raise ConfigError(f"must be > 0 s, got {fields['duration']}", path="scenario.duration")
    if not 0 < fields["period"] <= fields["duration"]:
        raise ConfigError(
            f"must be > 0 s and at most the duration ({fields['duration']} s), "
            f"got {fields['period']}",
            path="scenario.period",
        )
    ticks = fields["duration"] / fields["period"]
    if ticks > MAX_TICKS + 1:
        raise ConfigError(
            f"{fields['duration']:g} s at a period of {fields['period']:g} s is {ticks:.3g} "
            f"ticks; at most {MAX_TICKS:.0e} in one run (its log is kept whole): shorten the "
            "duration or lengthen the period", path="scenario.duration")
    if not 0 <= fields["seed"] < 2**63:
        raise ConfigError(f"must be in [0, 2^63), got {str(fields['seed'])[:30]}",
                          path="scenario.seed")

    plant = _plugin(raw, "plant", "plants", registry, required=False)
    drivers_raw = raw.get("drivers", [])
    if not isinstance(drivers_raw, list):
        raise ConfigError("expected an array of tables ([[drivers]])", path="drivers")
    drivers = tuple(
        plugin_table(table, f"drivers[{i}]", "drivers", registry)
        for i, table in enumerate(drivers_raw)
    )
    if plant is None and not drivers:
        raise ConfigError("a scenario needs a [plant] table or at least one [[drivers]] table")
    controller = _plugin(raw, "controller", "controllers", registry, required=True)
    task = _plugin(raw, "task", "tasks", registry, required=True)
    assert controller is not None and task is not None  # required=True guarantees it
    recording_raw = raw.get("recording", {})
    if not isinstance(recording_raw, Mapping):
        raise ConfigError("expected a table", path="recording")
    recording = RecordingConfig(**bind_parameters(_recording, recording_raw, path="recording"))
    if recording.flush_interval <= 0:
        raise ConfigError("must be > 0 s", path="recording.flush_interval")
    if recording.live:
        split_address(recording.live, "recording.live")
        recording = dataclasses.replace(recording, mcap=True)
    plant_class = registry.load("plants", plant.name) if plant is not None else None
    events = parse_events(raw.get("events", []), fields["duration"], plant_class)
    perception = _perception(raw.get("perception", {}), registry)
    shadows = _shadows(raw.get("shadows", []), registry)
    return Scenario(
        plant=plant, drivers=drivers, controller=controller, task=task,
        recording=recording, events=events, perception=MappingProxyType(perception),
        shadows=shadows, source=source, **fields,
    )


_LABEL = re.compile(r"^[A-Za-z][A-Za-z0-9_-]{0,39}$")


def _shadows(raw: Any, registry: Registry) -> tuple[ShadowConfig, ...]:
    if not isinstance(raw, list):
        raise ConfigError("expected an array of tables ([[shadows]])", path="shadows")
    shadows: list[ShadowConfig] = []
    for i, table in enumerate(raw):
        where = f"shadows[{i}]"
        if not isinstance(table, Mapping):
            raise ConfigError("expected a table", path=where)
        unknown = set(table) - {"name", "plant", "drivers"}
        if unknown:
            raise ConfigError(f"unknown key {sorted(unknown)[0]!r}; a shadow has name, plant "
                              "and drivers", path=where)
        name = table.get("name")
        if not isinstance(name, str) or not _LABEL.fullmatch(name):
            raise ConfigError(f"expected a label of letters, digits, '_' and '-', got "
                              f"{name!r}", path=f"{where}.name")
        if any(shadow.name == name for shadow in shadows):
            raise ConfigError(f"two shadows are named {name!r}", path=f"{where}.name")
        plant = plugin_table(table["plant"], f"{where}.plant", "plants", registry) \
            if "plant" in table else None
        drivers_raw = table.get("drivers", [])
        if not isinstance(drivers_raw, list):
            raise ConfigError("expected an array of tables", path=f"{where}.drivers")
        drivers = tuple(plugin_table(d, f"{where}.drivers[{k}]", "drivers", registry)
                        for k, d in enumerate(drivers_raw))
        if plant is None and not drivers:
            raise ConfigError("a shadow needs a plant or drivers", path=where)
        shadows.append(ShadowConfig(name, plant, drivers))
    return tuple(shadows)


def _perception(raw: Any, registry: Registry) -> dict[str, PluginConfig]:
    if not isinstance(raw, Mapping):
        raise ConfigError("expected a table of perceivers by label ([perception.<label>])",
                          path="perception")
    out = {}
    for label, table in raw.items():
        if not (label.isascii() and label.isidentifier()):
            raise ConfigError(f"a perceiver's label must be an ASCII identifier (letters "
                              f"a-z, A-Z, digits, _; it names the log's columns), got "
                              f"{label!r}", path="perception")
        out[label] = plugin_table(table, f"perception.{label}", "perceivers", registry)
    return out


def _plugin(
    raw: Mapping[str, Any], section: str, kind: str, registry: Registry, *, required: bool
) -> PluginConfig | None:
    table = raw.get(section)
    if table is None:
        if required:
            raise ConfigError(f"missing [{section}] table with at least a 'name'", path=section)
        return None
    return plugin_table(table, section, kind, registry)


def plugin_table(table: Any, section: str, kind: str, registry: Registry) -> PluginConfig:
    if not isinstance(table, Mapping):
        raise ConfigError("expected a table", path=section)
    name = table.get("name")
    if not isinstance(name, str):
        raise ConfigError("expected a string naming the plug-in", path=f"{section}.name")
    try:
        factory = registry.load(kind, name)
    except HandeyeError as exc:
        raise ConfigError(str(exc), path=f"{section}.name") from exc
    values = {k: v for k, v in table.items() if k != "name"}
    params = bind_parameters(factory, values, path=section)
    return PluginConfig(kind=kind, name=name, params=MappingProxyType(params))
