"""``handeye export-mcap RUN_DIR``: a finished run directory as ``run.mcap``.

Everything the directory holds goes in: every row of the log as ``/signals`` messages
(the declared signals by name), the CAN trace as ``/can``, the resolved scenario, the
metrics and the manifest as metadata. Camera frames and poses are not kept in a run
directory; ``handeye run --mcap`` records them as the run goes.
"""

from __future__ import annotations

import json
from pathlib import Path

from handeye_hal.errors import ConfigError
from handeye_hal.mcap_log import McapLog, can_messages
from handeye_hal.recording import load_log

__all__ = ["export_mcap"]


def export_mcap(directory: str | Path, out: str | Path | None = None) -> Path:
    """Write the MCAP file of the run in ``directory`` (default ``<directory>/run.mcap``).

    Raises
    ------
    ConfigError
        Not a run directory, or the MCAP file exists already.
    """
    directory = Path(directory)
    config = directory / "config.toml"
    if not config.is_file():
        raise ConfigError(f"{str(directory)!r} is not a run directory (no config.toml)")
    path = Path(out) if out is not None else directory / "run.mcap"
    if path.exists():
        raise ConfigError(f"{str(path)!r} exists; remove it or give --out")
    log = load_log(directory)
    mcap = McapLog(path, log.signals, config.read_text())
    try:
        for row in range(log.rows):
            values = {s.name: log[s.name][row] for s in log.signals}
            mcap.append(float(log["t"][row]), values)
        frames, start = can_messages(directory / "can.log")
        mcap.add_can(frames, start)
    finally:
        metadata = {}
        for name in ("metrics", "manifest"):
            file = directory / f"{name}.json"
            if file.is_file():
                metadata[name] = json.loads(file.read_text())
        mcap.finish(metadata)
    return path
