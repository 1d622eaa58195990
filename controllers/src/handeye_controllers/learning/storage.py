"""Learned state in open formats: a JSON description and an ``.npz`` of arrays.

Arrays are loaded with ``allow_pickle=False``; nothing is ever unpickled. Before anything
is loaded the archive is inspected: every member must be a plain float or integer array
and the whole must expand to at most :data:`MAX_BYTES`, so a small file that expands to
gigabytes is refused, not loaded. A state whose arrays lack a key, have the wrong shape or
hold NaN is refused by :func:`expect`, naming the array.
"""

from __future__ import annotations

import json
import math
import os
import stat
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError

__all__ = ["MAX_BYTES", "expect", "load_arrays", "read_npz", "save_arrays"]

FORMAT = "handeye-learned-state/1"
MAX_BYTES = 512 * 1024 * 1024
"""Largest expanded size of a state's arrays [bytes]."""


def save_arrays(directory: Path, description: Mapping[str, Any],
                arrays: Mapping[str, FloatArray]) -> None:
    """Write ``state.json`` (the description) and ``state.npz`` (the arrays) in ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    payload: dict[str, Any] = {key: np.asarray(value) for key, value in arrays.items()}
    np.savez(directory / "state.npz", **payload)
    (directory / "state.json").write_text(
        json.dumps({"format": FORMAT, **description}, indent=2) + "\n")


def load_arrays(directory: Path) -> tuple[dict[str, Any], dict[str, FloatArray]]:
    """Read what :func:`save_arrays` wrote; raise :class:`ConfigError` on anything else."""
    directory = Path(directory)
    where = f"learned state in {str(directory)!r}"
    try:
        description = json.loads((directory / "state.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{where}: state.json is not readable JSON: {exc}") from exc
    found = description.get("format") if isinstance(description, dict) else None
    if not isinstance(description, dict) or found != FORMAT:
        raise ConfigError(f"{where}: state.json is not a {FORMAT} file (format: {found!r})")
    return description, read_npz(directory / "state.npz", f"{where}: state.npz")


def read_npz(path: Path, where: str) -> dict[str, FloatArray]:
    """The arrays of an ``.npz`` file as float arrays, read without pickle.

    Raises :class:`ConfigError` naming ``where`` when the file is unreadable, is no
    ``.npz``, expands to more than :data:`MAX_BYTES`, or holds anything but numbers.
    """
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # a FIFO would block, /dev/zero not end
            raise ConfigError(f"{where} is not a regular file (a device, FIFO or "
                              "directory); give the .npz file itself")
        with zipfile.ZipFile(path) as archive:
            expanded = sum(m.file_size for m in archive.infolist())
            if expanded > MAX_BYTES:
                raise ConfigError(f"{where} expands to {expanded / 1e6:.0f} MB, more than "
                                  f"the {MAX_BYTES / 1e6:.0f} MB an archive may have")
            for member in archive.infolist():  # what each array's own header claims
                with archive.open(member) as handle:
                    _check_header(handle, member.filename, where)
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except ConfigError:
        raise
    except MemoryError as exc:
        raise ConfigError(f"{where} holds arrays too large to load") from exc
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError, zlib.error,
            NotImplementedError, RuntimeError) as exc:  # the last two: unknown or encrypted
        raise ConfigError(f"{where} is not a readable .npz archive: "
                          f"{type(exc).__name__}: {exc}") from exc
    for key, array in arrays.items():
        if array.dtype.kind not in "fiu":
            raise ConfigError(f"{where}: array {key!r} holds {array.dtype}, expected numbers")
    return {k: a.astype(float) for k, a in arrays.items()}


def _check_header(handle: Any, name: str, where: str) -> None:
    """Refuse an array whose ``.npy`` header claims more than :data:`MAX_BYTES` (numpy
    would allocate what the header says before reading a byte of it)."""
    version = np.lib.format.read_magic(handle)
    if version == (1, 0):
        shape, _, dtype = np.lib.format.read_array_header_1_0(handle)
    else:
        shape, _, dtype = np.lib.format.read_array_header_2_0(handle)
    claimed = math.prod(shape) * dtype.itemsize
    if claimed > MAX_BYTES:
        raise ConfigError(f"{where}: the array {name.removesuffix('.npy')!r} claims shape "
                          f"{shape} ({claimed / 1e6:.0f} MB), more than the "
                          f"{MAX_BYTES / 1e6:.0f} MB an archive may have")


def expect(arrays: Mapping[str, FloatArray], key: str, shape: tuple[int | None, ...],
           where: str) -> FloatArray:
    """The array ``key`` of a loaded state, checked: present, of ``shape`` (None: any
    length on that axis) and finite."""
    if key not in arrays:
        raise ConfigError(f"{where}: the array {key!r} is missing (has: "
                          f"{', '.join(sorted(arrays)) or 'none'})")
    array = arrays[key]
    if array.ndim != len(shape) or any(n is not None and n != m
                                       for n, m in zip(shape, array.shape, strict=True)):
        wanted = "(" + ", ".join("N" if n is None else str(n) for n in shape) + ")"
        raise ConfigError(f"{where}: the array {key!r} has shape {array.shape}, expected "
                          f"{wanted}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{where}: the array {key!r} holds NaN or infinite values")
    return array


def expect_controller(description: Mapping[str, Any], controller: str, hidden: int,
                      directory: Path) -> None:
    """Refuse a learned state saved by another controller or for another network size."""
    if description.get("controller") != controller or description.get("hidden") != hidden:
        raise ConfigError(f"learned state in {directory} is of controller "
                          f"{description.get('controller')!r} with hidden = "
                          f"{description.get('hidden')!r}; expected {controller!r} with "
                          f"hidden = {hidden}")
