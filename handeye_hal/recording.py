"""Run directories, written as the run goes so a crash loses at most the last moments.

A run directory holds:

``config.toml``       the resolved scenario (SI keys, defaults filled); runnable again
``manifest.json``     versions, seed, status, wall and simulated time, overruns
``log.csv``           the time series, one row per tick, one named column per signal
``log.columns.json``  unit and meaning of every column
``metrics.json``      named scalar metrics (written at the end, also after a failure)
``run.log``           the text log of the run
``plots/*.png``       what happened next to what was wanted

Why CSV for the time series: it is appended and flushed row by row (a killed process leaves
every flushed row readable, where a Parquet or Feather file without its footer is lost),
and it loads in one call, ``pandas.read_csv(path)`` or
``numpy.genfromtxt(path, delimiter=",", names=True)``, with no extra dependency.
"""

from __future__ import annotations

import csv
import datetime as _dt
import importlib.metadata
import json
import logging
import math
import platform
import time
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
import tomli_w

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError

__all__ = ["RunRecorder", "load_log", "package_versions"]

_PACKAGES = (
    "handeye-hal", "handeye-plants", "handeye-drivers", "handeye-controllers", "numpy",
    "scipy", "matplotlib", "exudyn", "python-can", "canopen", "pymunk",
    "opencv-python-headless", "filterpy", "pythonfmu", "fmpy",
)

_PACKAGE_LOGGERS = ("handeye_hal", "handeye_plants", "handeye_drivers", "handeye_controllers")


def package_versions() -> dict[str, str]:
    """Versions of the installed packages the framework may use."""
    versions = {}
    for name in _PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return versions


def load_log(directory: str | Path) -> dict[str, FloatArray]:
    """Load a run's ``log.csv`` as a column name -> array mapping (shape (N,) each)."""
    path = Path(directory) / "log.csv"
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = [row for row in reader if len(row) == len(header)]
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


class RunRecorder:
    """Writes one run directory.

    Parameters
    ----------
    directory : Path
        Created if missing; must not already hold a run (a ``manifest.json``).
    config : mapping
        The resolved scenario, written as ``config.toml``.
    seed : int
    flush_interval : float
        Longest wall time between flushes of the log [s].
    """

    def __init__(
        self, directory: Path, config: Mapping[str, Any], *, seed: int, flush_interval: float = 0.5
    ) -> None:
        self.directory = Path(directory)
        self.flush_interval = flush_interval
        self._manifest: dict[str, Any] = {
            "scenario": config.get("name", ""),
            "status": "running",
            "seed": seed,
            "started": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "python": platform.python_version(),
            "platform": platform.platform(),
            "packages": package_versions(),
        }
        self._columns: list[str] = []
        self._index: set[str] = set()
        self._units: dict[str, dict[str, str]] = {}
        self._data: list[FloatArray] = []
        self._csv_handle: IO[str] | None = None
        self._writer: Any = None
        self._last_flush = time.monotonic()
        self._log_handler: logging.Handler | None = None
        self._saved_levels: dict[str, int] = {}
        self._start_wall = time.perf_counter()

        if (self.directory / "manifest.json").exists():
            raise ConfigError(
                f"run directory {str(self.directory)!r} already holds a run; "
                "choose another --out or delete it"
            )
        self.directory.mkdir(parents=True, exist_ok=True)
        (self.directory / "config.toml").write_text(tomli_w.dumps(_toml_ready(config)))
        self._write_manifest()
        self._attach_log()

    @property
    def wall_time(self) -> float:
        """Wall time since the recorder was created [s], frozen when it is closed."""
        return float(self._manifest.get("wall_time", time.perf_counter() - self._start_wall))

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(self._columns)

    def declare(self, name: str, unit: str, description: str) -> None:
        """Describe a column (before the first row)."""
        self._units[name] = {"unit": unit, "description": description}

    def append(self, row: Mapping[str, float]) -> None:
        """Add one tick. The first row fixes the columns; a later row's missing ones are NaN."""
        if not self._columns:
            self._start(list(row))
        if len(row) > len(self._columns) or any(c not in self._index for c in row):
            extra = sorted(set(row) - set(self._columns))
            raise ValueError(f"log row has columns the first row did not have: {extra}")
        values = np.fromiter(
            (row.get(c, math.nan) for c in self._columns), dtype=float, count=len(self._columns)
        )
        self._data.append(values)
        self._writer.writerow([_fmt(v) for v in values])
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def flush(self) -> None:
        if self._csv_handle is not None:
            self._csv_handle.flush()
        self._last_flush = time.monotonic()

    def log(self) -> dict[str, FloatArray]:
        """The rows so far as column name -> array (shape (N,))."""
        if not self._data:
            return {name: np.zeros(0) for name in self._columns}
        table = np.vstack(self._data)
        return {name: table[:, i] for i, name in enumerate(self._columns)}

    def update_manifest(self, **fields: Any) -> None:
        self._manifest.update(fields)
        self._write_manifest()

    def write_metrics(self, metrics: Mapping[str, float]) -> None:
        clean = {k: (float(v) if math.isfinite(float(v)) else None) for k, v in metrics.items()}
        (self.directory / "metrics.json").write_text(json.dumps(clean, indent=2) + "\n")

    def close(self, status: str, **fields: Any) -> None:
        """Flush everything and write the final manifest; idempotent."""
        if self._csv_handle is not None:
            self._csv_handle.close()
            self._csv_handle = None
        fields.setdefault("wall_time", time.perf_counter() - self._start_wall)
        fields["finished"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        self.update_manifest(status=status, **fields)
        if self._log_handler is not None:
            for name, level in self._saved_levels.items():
                logging.getLogger(name).setLevel(level)
            logging.getLogger().removeHandler(self._log_handler)
            self._log_handler.close()
            self._log_handler = None

    def _start(self, columns: list[str]) -> None:
        self._columns = columns
        self._index = set(columns)
        self._csv_handle = (self.directory / "log.csv").open("w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._csv_handle)
        self._writer.writerow(columns)
        described = {c: self._units.get(c, {"unit": "", "description": ""}) for c in columns}
        (self.directory / "log.columns.json").write_text(json.dumps(described, indent=2) + "\n")

    def _write_manifest(self) -> None:
        path = self.directory / "manifest.json"
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self._manifest, indent=2) + "\n")
        tmp.replace(path)  # atomic: a crash never leaves half a manifest

    def _attach_log(self) -> None:
        handler = logging.FileHandler(self.directory / "run.log", encoding="utf-8")
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        handler.setLevel(logging.INFO)
        logging.getLogger().addHandler(handler)
        # The package loggers pass INFO to run.log for the duration of the run only.
        self._saved_levels = {}
        for name in _PACKAGE_LOGGERS:
            logger = logging.getLogger(name)
            self._saved_levels[name] = logger.level
            if logger.getEffectiveLevel() > logging.INFO:
                logger.setLevel(logging.INFO)
        self._log_handler = handler


def _fmt(value: float) -> str:
    return repr(float(value))


def _toml_ready(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _toml_ready(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_toml_ready(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
