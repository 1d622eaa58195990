"""Learned state in open formats: a JSON description and an ``.npz`` of arrays.

Arrays are loaded with ``allow_pickle=False``; nothing is ever unpickled.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError

__all__ = ["load_arrays", "save_arrays"]

FORMAT = "handeye-learned-state/1"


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
    try:
        description = json.loads((directory / "state.json").read_text())
        with np.load(directory / "state.npz", allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot load learned state from {str(directory)!r}: {exc}") from exc
    if description.get("format") != FORMAT:
        raise ConfigError(f"{directory}/state.json is not a {FORMAT} file "
                          f"(format: {description.get('format')!r})")
    return description, arrays
