"""Run directories, written as the run goes so a crash loses at most the last moments.

A run directory holds:

``config.toml``       the resolved scenario (SI keys, defaults filled); runnable again
``manifest.json``     versions, seed, status, wall and simulated time, overruns
``log.csv``           the time series, one row per tick, one named column per signal
``log.columns.json``  the declared signals: name, unit, shape, meaning, columns
``metrics.json``      named scalar metrics (written at the end, also after a failure)
``run.log``           the text log of the run
``plots/*.png``       what happened next to what was wanted

Why CSV for the time series: it is appended and flushed row by row (a killed process leaves
every flushed row readable, where a Parquet or Feather file without its footer is lost),
and it loads in one call, ``pandas.read_csv(path)`` or
``numpy.genfromtxt(path, delimiter=",", names=True)``, with no extra dependency.
"""

from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import errno
import importlib.metadata
import io
import json
import math
import os
import platform
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import tomli_w

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.manifest import Manifest
from handeye_hal.runlog import RunLog
from handeye_hal.signals import Signal, SignalError

if TYPE_CHECKING:
    from handeye_hal.session import TickRecord

__all__ = ["RunRecorder", "load_log", "package_versions"]

_PACKAGES = (
    "handeye-hal", "handeye-plants", "handeye-drivers", "handeye-controllers", "numpy",
    "scipy", "matplotlib", "exudyn", "python-can", "canopen", "pymunk",
    "opencv-python-headless", "filterpy", "pythonfmu", "fmpy",
)

LOG_FORMAT = "handeye-log/2"
"""Version of ``log.columns.json``'s layout."""



def package_versions() -> dict[str, str]:
    """Versions of the installed packages the framework may use."""
    versions = {}
    for name in _PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return versions


def load_log(directory: str | Path) -> RunLog:
    """Load a run's log: every declared signal as an array of its shape, (N, *shape).

    Rows cut short by a crash are dropped (a last line without its line end, whatever
    its number of fields). ``log["q"]`` is (N, n_joints);
    ``log.as_columns()`` gives the CSV's columns one by one.

    Raises
    ------
    ConfigError
        The directory holds no log, or its ``log.columns.json`` does not describe it.
    """
    directory = Path(directory)
    try:
        declared = json.loads((directory / "log.columns.json").read_text(encoding="utf-8"))
        signals = [Signal.from_json(item) for item in declared["signals"]]
        text = (directory / "log.csv").read_text(encoding="utf-8")
        if not text.endswith("\n"):  # a row cut inside its last field by a crash: it is
            text = text[:text.rfind("\n") + 1]  # not the value that was recorded
        reader = csv.reader(io.StringIO(text, newline=""))
        header = next(reader)
        rows = [row for row in reader if len(row) == len(header)]
    except (OSError, ValueError, KeyError, TypeError, StopIteration) as exc:
        raise ConfigError(f"{str(directory)!r} holds no readable run log (log.csv with "
                          f"log.columns.json): {exc}") from exc
    expected = [c for s in signals for c in s.columns()]
    if header != expected:
        raise ConfigError(f"{directory}/log.csv has columns {header[:5]}..., but "
                          f"log.columns.json declares {expected[:5]}...")
    try:
        table = np.array(rows, dtype=float).reshape(len(rows), len(header))
    except ValueError as exc:
        raise ConfigError(f"{directory}/log.csv holds a value that is not a number: {exc}"
                          ) from exc
    if "t" in header and not np.all(np.isfinite(table[:, header.index("t")])):
        bad = int(np.argmin(np.isfinite(table[:, header.index("t")])))
        raise ConfigError(f"{directory}/log.csv: the time t of row {bad + 1} is not a finite "
                          "number; the log is corrupt")
    return RunLog(signals, table)


def _refuse_foreign(directory: Path) -> None:
    """A run goes into a new or empty directory: one holding other files (and no run, which
    the manifest's claim refuses) would be mixed with the run's."""
    if not directory.is_dir() or (directory / "manifest.json").exists():
        return
    try:
        held = sorted(entry.name for entry in directory.iterdir())
    except OSError:
        return  # creating the run's files says what is wrong
    if held:
        raise ConfigError(f"{str(directory)!r} exists and holds other files "
                          f"({', '.join(held[:3])}{', ...' if len(held) > 3 else ''}); choose "
                          "a new or empty run directory (--out)")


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
        fields: dict[str, Any] = {
            "scenario": config.get("name", ""),
            "status": "running",
            "seed": seed,
            "python": platform.python_version(),
            "platform": platform.platform(),
            "packages": package_versions(),
        }
        self._signals: tuple[Signal, ...] = ()
        self._slices: dict[str, tuple[int, int]] = {}
        self._width = 0
        self._data: list[FloatArray] = []
        self._log_file: _RowFile | None = None
        self._last_flush = time.monotonic()
        self._start_wall = time.perf_counter()

        _refuse_foreign(self.directory)
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"cannot create the run directory {str(self.directory)!r}: "
                              f"{exc.strerror}; choose another --out") from exc
        self.manifest = Manifest(self.directory, fields)  # claims the directory, or raises
        try:
            (self.directory / "config.toml").write_text(tomli_w.dumps(_toml_ready(config)),
                                                        encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"cannot write to the run directory {str(self.directory)!r}: "
                              f"{exc.strerror}") from exc

    @property
    def wall_time(self) -> float:
        """Wall time since the recorder was created [s], frozen when it is closed."""
        return float(self.manifest.fields.get("wall_time",
                                              time.perf_counter() - self._start_wall))

    @property
    def signals(self) -> tuple[Signal, ...]:
        return self._signals

    @property
    def rows(self) -> int:
        """Ticks recorded so far."""
        return len(self._data)

    def start(self, signals: Sequence[Signal]) -> None:
        """Fix the log's signals (names qualified, e.g. ``ctrl.error``) and write the
        header of ``log.csv`` and ``log.columns.json``; once, before the first row."""
        names = [s.name for s in signals]
        duplicate = sorted({n for n in names if names.count(n) > 1})
        if duplicate:
            raise SignalError(f"signals declared twice: {duplicate}")
        self._signals = tuple(signals)
        self._slices = {}
        offset = 0
        for signal in signals:
            self._slices[signal.name] = (offset, offset + signal.size)
            offset += signal.size
        self._width = offset
        columns = [c for s in signals for c in s.columns()]
        header = io.StringIO()
        csv.writer(header, lineterminator="\n").writerow(columns)
        self._log_file = _RowFile(self.directory / "log.csv")
        self._log_file.write(header.getvalue())
        described = {"format": LOG_FORMAT, "signals": [s.to_json() for s in signals]}
        (self.directory / "log.columns.json").write_text(json.dumps(described, indent=2) + "\n")

    def append(self, values: Mapping[str, FloatArray]) -> None:
        """Add one tick: a value of its declared shape for every declared signal."""
        if self._log_file is None:
            raise SignalError("append() before start(): declare the signals first")
        row = np.full(self._width, math.nan)
        for name, value in values.items():
            try:
                start, stop = self._slices[name]
            except KeyError:
                raise SignalError(f"log row has an undeclared signal {name!r}") from None
            row[start:stop] = np.ravel(value)
        self._log_file.write(",".join(map(_fmt, row)) + "\n")  # or raise, writing nothing
        self._data.append(row)
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def record(self, tick: TickRecord) -> None:
        """A session's sink: one row of the tick's declared signals."""
        self.append(tick.values)

    def flush(self) -> None:
        """Ask the OS to put the log on the disk (every row is in the OS's hands already)."""
        if self._log_file is not None:
            self._log_file.sync()
        self._last_flush = time.monotonic()

    def log(self) -> RunLog:
        """The rows so far."""
        table = np.vstack(self._data) if self._data else np.zeros((0, self._width))
        return RunLog(self._signals, table)

    def update_manifest(self, **fields: Any) -> None:
        self.manifest.update(**fields)

    def close(self, status: str, **fields: Any) -> None:
        """Flush everything and write the final manifest; idempotent.

        The manifest is written even when the log cannot be (a full disk): it then says
        so in ``log_error``.
        """
        if self._log_file is not None:
            self._log_file.close()
            self._log_file = None
        fields.setdefault("wall_time", time.perf_counter() - self._start_wall)
        fields["finished"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        self.update_manifest(status=status, **fields)


class _RowFile:
    """``log.csv``, one ``os.write`` per row: a row reaches the OS at once, whole or not at
    all (a write cut short by a full disk is truncated away and raises), so the file holds
    exactly the rows the run recorded, also when the process is killed."""

    def __init__(self, path: Path) -> None:
        self._path = str(path)
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._offset = 0

    def write(self, text: str) -> None:
        data = text.encode("utf-8")
        try:
            written = os.write(self._fd, data)
            if written < len(data):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self._path)
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, self._offset)
                os.lseek(self._fd, self._offset, os.SEEK_SET)
            if exc.filename is None:
                raise OSError(exc.errno, exc.strerror, self._path) from exc
            raise
        self._offset += written

    def sync(self) -> None:
        with contextlib.suppress(OSError):
            os.fsync(self._fd)

    def close(self) -> None:
        self.sync()
        os.close(self._fd)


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
