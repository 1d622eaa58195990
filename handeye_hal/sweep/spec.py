"""Sweep files: a scenario, seeds and a grid of ``--set`` overrides, expanded to points.

::

    scenario = "../oscar-positioning.toml"   # relative to this file
    seeds = [1, 2, 3]                        # or seeds = { start = 1, stop = 4 }
    out = "runs/sweeps/oscar-positioning"    # default: runs/sweeps/<sweep file's name>

    [set]                                    # the same for every point
    "task.goals" = 800

    [grid]                                   # one point per combination, times the seeds
    "controller.null_samples" = [true, false]

    [diverged]                               # optional: a run with a metric beyond its
    "error_step1_m" = 0.5                    # bound has diverged: counted, not averaged

Each point is an ordinary run directory, named after its grid values and seed and the
hash of its resolved configuration: a point whose hash already has a completed run is
not run again.
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
import itertools
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from handeye_hal.errors import ConfigError
from handeye_hal.scenario import load_scenario, parse_toml

MAX_POINTS = 10_000
"""Most points (runs) of one sweep: beyond it, validating alone takes minutes."""

__all__ = ["Point", "SweepSpec", "load_sweep"]


@dataclass(frozen=True)
class Point:
    """One run of a sweep.

    Attributes
    ----------
    values : mapping of str to value
        The grid values of this point (``--set`` keys).
    seed : int
    overrides : tuple of str
        Every ``--set`` of the run (the fixed ones and the grid's).
    config_hash : str
        SHA-256 of the resolved scenario (hex).
    name : str
        The run directory's name.
    """

    values: Mapping[str, Any]
    seed: int
    overrides: tuple[str, ...]
    config_hash: str
    name: str


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file."""

    scenario: Path
    seeds: tuple[int, ...]
    fixed: Mapping[str, Any]
    grid: Mapping[str, tuple[Any, ...]]
    out: Path
    source: Path | None = None
    diverged: Mapping[str, float] = dataclasses.field(default_factory=dict)
    """Metric -> bound: a completed run with a metric beyond its bound (or not finite)
    counts as diverged, apart from the summary's statistics."""

    @property
    def parameters(self) -> tuple[str, ...]:
        """The swept keys, in the order of the grid."""
        return tuple(self.grid)

    @property
    def size(self) -> int:
        """How many points: grid combinations times seeds."""
        return math.prod(len(v) for v in self.grid.values()) * len(self.seeds)

    def points(self, progress: bool = False) -> list[Point]:
        """Every (grid combination, seed), validated by loading its scenario (with a
        progress bar on standard error when that takes more than two seconds)."""
        from tqdm import tqdm

        out = []
        combinations = itertools.product(*self.grid.values()) if self.grid else [()]
        bar = tqdm(total=self.size, desc="validating", unit="point", delay=2.0,
                   disable=not progress, leave=False, dynamic_ncols=True)
        for combination in combinations:
            values = dict(zip(self.grid, combination, strict=True))
            settings = {**self.fixed, **values}
            overrides = tuple(f"{k}={_toml_value(v)}" for k, v in settings.items())
            for seed in self.seeds:
                scenario = load_scenario(self.scenario, overrides, seed=seed)
                digest = config_hash(scenario.to_dict())
                out.append(Point(values, seed, overrides, digest,
                                 _name(values, seed, digest)))
                bar.update(1)
        bar.close()
        return out


def config_hash(config: Mapping[str, Any]) -> str:
    """SHA-256 of a resolved scenario (its TOML-ready dictionary), hex."""
    text = json.dumps(config, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def _name(values: Mapping[str, Any], seed: int, digest: str) -> str:
    parts = [f"{key.rsplit('.', 1)[-1]}={_toml_value(value)}" for key, value in values.items()]
    slug = re.sub(r"[^A-Za-z0-9=.,_-]+", "_", ",".join([*parts, f"seed={seed}"]))
    return f"{slug[:100]}-{digest[:10]}"


def _seeds(raw: Any) -> tuple[int, ...]:
    if isinstance(raw, (list, tuple)) and raw and all(
            isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63 for s in raw):
        if len(raw) > MAX_POINTS:
            raise ConfigError(f"{len(raw)} seeds; at most {MAX_POINTS} points in one sweep: "
                              "split it", path="seeds")
        duplicates = sorted(s for s, n in collections.Counter(raw).items() if n > 1)
        if duplicates:
            raise ConfigError(f"seeds {duplicates} are given twice: each seed is one run; "
                              "list each once", path="seeds")
        return tuple(raw)
    if isinstance(raw, Mapping) and set(raw) <= {"start", "stop"} and all(
            isinstance(raw.get(k), int) and not isinstance(raw.get(k), bool)
            for k in ("start", "stop")) and 0 <= raw["start"] < raw["stop"] < 2**63:
        if raw["stop"] - raw["start"] > MAX_POINTS:
            raise ConfigError(f"a range of {raw['stop'] - raw['start']} seeds; at most "
                              f"{MAX_POINTS} points in one sweep: split it", path="seeds")
        return tuple(range(raw["start"], raw["stop"]))
    raise ConfigError(f"expected a list of distinct seeds in [0, 2^63) or "
                      f"{{ start = a, stop = b }} with 0 <= a < b, got {str(raw)[:80]}",
                      path="seeds")


def load_sweep(path: str | Path, *, out: str | Path | None = None,
               seeds: Sequence[int] | None = None) -> SweepSpec:
    """Read and validate a sweep file (every point's scenario is loaded once).

    Raises
    ------
    ConfigError
        The file cannot be read, a key is unknown, or a point's scenario is invalid
        (the message names the point's overrides).
    """
    path = Path(path)
    try:
        raw = parse_toml(path.read_text(encoding="utf-8"), str(path))
    except OSError as exc:
        raise ConfigError(f"cannot read sweep {str(path)!r}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start})") from exc
    unknown = sorted(set(raw) - {"scenario", "seeds", "set", "grid", "out", "diverged"})
    if unknown:
        raise ConfigError(f"unknown keys {unknown} (accepted: scenario, seeds, set, grid, "
                          "out, diverged)", path=str(path))
    diverged = raw.get("diverged", {})
    if not isinstance(diverged, Mapping) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in diverged.values()):
        raise ConfigError("expected a table of metric = finite bound (a run whose metric "
                          "exceeds it counts as diverged)", path="diverged")
    if not isinstance(raw.get("scenario"), str):
        raise ConfigError("expected the path of a scenario file", path="scenario")
    scenario = (path.parent / raw["scenario"]).resolve()
    fixed = raw.get("set", {})
    grid = raw.get("grid", {})
    if not isinstance(fixed, Mapping) or not isinstance(grid, Mapping):
        raise ConfigError("[set] and [grid] must be tables of --set keys")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"expected a non-empty list of values, got {values!r}",
                              path=f"grid.{key}")
        twice = sorted(v for v, n in collections.Counter(_toml_value(v) for v in values).items()
                       if n > 1)
        if twice:
            raise ConfigError(f"values {', '.join(twice)} are given twice: each value is one "
                              "point; list each once", path=f"grid.{key}")
    if "out" in raw and (not isinstance(raw["out"], str) or not raw["out"].strip()):
        raise ConfigError(f"expected the sweep directory as a path string, got "
                          f"{raw['out']!r}", path="out")
    default_out = Path("runs") / "sweeps" / path.stem
    spec = SweepSpec(scenario=scenario,
                     seeds=_seeds(list(seeds)) if seeds else _seeds(raw.get("seeds", [0])),
                     fixed=dict(fixed), grid={k: tuple(v) for k, v in grid.items()},
                     out=Path(out) if out is not None else Path(raw.get("out", default_out)),
                     source=path, diverged={k: float(v) for k, v in diverged.items()})
    if spec.size > MAX_POINTS:
        raise ConfigError(f"{spec.size} points ({' × '.join(str(len(v)) for v in grid.values())}"
                          f" grid values × {len(spec.seeds)} seeds); at most {MAX_POINTS} in one "
                          "sweep: split it into several sweep files", path=str(path))
    return spec
