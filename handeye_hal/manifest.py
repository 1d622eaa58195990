"""A run's ``manifest.json``: claimed once, always complete, written even on a full disk.

- **Claimed atomically**: the file is created with ``O_CREAT | O_EXCL``, so of two runs
  started at the same moment on one directory exactly one proceeds; the other gets a
  clear error and writes nothing there.
- **Always complete**: every update goes to a temporary file of its own
  (``tempfile.mkstemp``) and replaces the manifest with ``os.replace``; a crash leaves
  the old manifest or the new one, never half of one.
- **Written on a full disk**: the first manifest is padded to :data:`RESERVED` bytes; when a
  temporary file cannot be written (``ENOSPC``) the manifest is overwritten in place,
  inside the space it already holds.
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
import tempfile
from pathlib import Path
from typing import Any

from handeye_hal.errors import ConfigError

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
        with os.fdopen(descriptor, "w", encoding="utf-8") as handle:
            handle.write(self._text().ljust(RESERVED))

    def update(self, **fields: Any) -> None:
        """Add or change fields and write the manifest (atomically when there is room)."""
        self.fields.update(fields)
        text = self._text()
        try:
            descriptor, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=".manifest-",
                                               suffix=".json")
            try:
                with os.fdopen(descriptor, "w", encoding="utf-8") as handle:
                    handle.write(text)
                os.replace(tmp, self.path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
                raise
            self._overwrite_in_place(text)

    def _overwrite_in_place(self, text: str) -> None:
        """On a full disk: write into the space the manifest already has."""
        data = text.encode("utf-8")
        with self.path.open("r+b") as handle:
            size = handle.seek(0, os.SEEK_END)
            handle.seek(0)
            handle.write(data[:size] if len(data) > size else data.ljust(size))

    def _text(self) -> str:
        return json.dumps(self.fields, indent=2) + "\n"


def read_manifest(directory: str | Path) -> dict[str, Any]:
    """The manifest of a run directory (padding and all), or raise ConfigError."""
    path = Path(directory) / "manifest.json"
    try:
        return dict(json.loads(path.read_text(encoding="utf-8")))
    except FileNotFoundError:
        raise ConfigError(f"{str(directory)!r} is not a run directory (no manifest.json)"
                          ) from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{str(path)!r} is not readable: {exc}") from exc


def run_state(manifest: dict[str, Any]) -> str:
    """The run's status; ``"killed"`` for a run left at ``"running"`` whose process is gone
    (on this host), ``"running"`` while it is alive or on another host."""
    status = str(manifest.get("status", "unknown"))
    if status != "running" or manifest.get("host") != platform.node():
        return status
    pid = manifest.get("pid")
    if not isinstance(pid, int) or pid == os.getpid():
        return status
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
