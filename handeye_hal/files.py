"""Writing a run's small files so that a crash or a full disk never leaves half of one.

:func:`write_text_atomic` writes to a temporary file beside the target and renames it over
the target: a reader sees the old file or the new one, never a cut one, and on a full disk
the old one stays (or, for a new file, none appears). :func:`json_ready` makes data
strict JSON (non-finite numbers become ``null``), which every JSON reader, JavaScript's
``JSON.parse`` among them, takes.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["json_ready", "write_text_atomic"]


def write_text_atomic(path: str | Path, text: str, *, mode: int = 0o644) -> None:
    """Replace ``path`` with ``text`` (UTF-8) in one step, with permissions ``mode``.

    Raises
    ------
    OSError
        The file could not be written (a full disk, no permission); ``path`` is as it was.
    """
    path = Path(path)
    descriptor, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}-",
                                       suffix=".tmp")
    try:
        with os.fdopen(descriptor, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, mode)  # mkstemp makes 0600; the run's files are readable as any other
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def json_ready(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (nested mappings and lists)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value
