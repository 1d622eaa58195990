"""A run's ``manifest.json``: claimed once, always complete, written even on a full disk.

- **Claimed atomically**: the file is created with ``O_CREAT | O_EXCL``, so of two runs
  started at the same moment on one directory exactly one proceeds; the other gets a
  clear error and writes nothing there.
- **Always complete**: every update goes to a temporary file of its own and replaces the
  manifest with ``os.replace``; a crash leaves the old manifest or the new one, never half
  of one. It is strict JSON (NaN becomes null) and mode 0644 like the run's other files.
- **Written on a full disk**: every manifest is padded to :data:`RESERVED` bytes; when a
  temporary file cannot be written (``ENOSPC``) the manifest is overwritten in place,
  inside the space it already holds (keeping the fields that say how the run ended if the
  whole no longer fits). On a disk full from the start no empty manifest is left.
- **Knows its process**: the manifest names the host and process of the run, so a run
  left at ``"running"`` by a killed process is told from one still going
  (:func:`run_state`).
"""

from __future__ import annotations

import datetime as _dt
import errno
import json
import os
import platform
from pathlib import Path
from typing import Any

from handeye_hal.errors import ConfigError
from handeye_hal.files import json_ready, write_text_atomic

__all__ = ["RESERVED", "Manifest", "read_manifest", "run_state"]

RESERVED = 16384
"""Bytes the first manifest takes on disk, so later ones fit in place [bytes]."""


class Manifest:
    """The manifest of the run directory ``directory`` (claimed on construction).

    Raises
    ------
    ConfigError
        The directory already holds a run (or another run claimed it first), or it cannot
        be created or written (a file in the way, no permission, a read-only file system).
    """

    def __init__(self, directory: Path, fields: dict[str, Any]) -> None:
        self.path = Path(directory) / "manifest.json"
        self.fields = dict(fields)
        self.fields.update(host=platform.node(), pid=os.getpid(),
                           process_started=_process_start(os.getpid()), started=_now())
        try:
            descriptor = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            raise ConfigError(f"run directory {str(self.path.parent)!r} already holds a run; "
                              "choose another --out or delete it") from None
        except OSError as exc:
            raise ConfigError(f"cannot create {str(self.path)!r}: {exc.strerror}; choose "
                              "another --out") from exc
        try:
            with os.fdopen(descriptor, "w", encoding="utf-8") as handle:
                handle.write(self._text().ljust(RESERVED))
        except OSError as exc:  # an already full disk: leave no empty claim behind
            self.path.unlink(missing_ok=True)
            raise ConfigError(f"cannot write {str(self.path)!r}: {exc.strerror}; free some "
                              "space or choose another --out") from exc

    def update(self, **fields: Any) -> None:
        """Add or change fields and write the manifest (atomically when there is room)."""
        self.fields.update(fields)
        text = self._text()
        try:  # padded as the first: the reserved space stays for a full disk later
            write_text_atomic(self.path, text.ljust(RESERVED))
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
                raise
            self._overwrite_in_place(text)

    def _overwrite_in_place(self, text: str) -> None:
        """On a full disk: write into the space the manifest already has; a manifest that
        has outgrown it keeps what says how the run ended (status, error, ticks, times) and
        says it was shortened."""
        data = text.encode("utf-8")
        with self.path.open("r+b") as handle:
            size = handle.seek(0, os.SEEK_END)
            if len(data) > size:
                essential = {k: v for k, v in self.fields.items() if k in _ESSENTIAL}
                essential["shortened"] = "the disk was full: fields other than these are lost"
                data = _dump(essential).encode("utf-8")[:size]
            handle.seek(0)
            handle.write(data.ljust(size))

    def _text(self) -> str:
        return _dump(self.fields)


_ESSENTIAL = ("scenario", "status", "seed", "error", "ticks", "sim_time", "wall_time",
              "started", "finished", "host", "pid", "process_started", "stop_signal")


def _dump(fields: dict[str, Any]) -> str:
    """Strict JSON: a NaN or infinity becomes null."""
    return json.dumps(json_ready(fields), indent=2, allow_nan=False) + "\n"


def read_manifest(directory: str | Path) -> dict[str, Any]:
    """The manifest of a run directory (padding and all), or raise ConfigError."""
    path = Path(directory) / "manifest.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{str(directory)!r} is not a run directory (no manifest.json)"
                          ) from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{str(path)!r} is not readable: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{str(path)!r} is no run manifest: expected a JSON object, got "
                          f"{type(data).__name__} {str(data)[:40]}")
    return data


def run_state(manifest: dict[str, Any]) -> str:
    """The run's status; ``"killed"`` for a run left at ``"running"`` whose process is gone
    (on this host), ``"running"`` while it is alive or on another host."""
    status = str(manifest.get("status", "unknown"))
    if status != "running" or manifest.get("host") != platform.node():
        return status
    pid = manifest.get("pid")
    if not isinstance(pid, int) or not 0 < pid < 2**22 or pid == os.getpid():
        return status  # (Linux's pids are below 2^22; anything else names no process)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return "killed"
    except PermissionError:
        pass  # alive, someone else's
    started = manifest.get("process_started")
    if started is not None and _process_start(pid) not in (None, started):
        return "killed"  # the number was reused by another process
    return status


def _process_start(pid: int) -> int | None:
    """When process ``pid`` started, in clock ticks since boot (Linux), else None."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[19])


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
