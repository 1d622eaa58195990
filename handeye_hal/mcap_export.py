"""``handeye export-mcap RUN_DIR``: a finished run directory as ``run.mcap``.

Everything the directory holds goes in: every row of the log as ``/signals`` messages
(the declared signals by name), the CAN trace as ``/can``, the resolved scenario, the
metrics and the manifest as metadata. Camera frames and poses are not kept in a run
directory; ``handeye run --mcap`` records them as the run goes.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from handeye_hal.errors import ConfigError
from handeye_hal.mcap_log import McapLog, can_messages
from handeye_hal.recording import load_log
from handeye_hal.scenario import load_scenario

__all__ = ["export_mcap"]

log_ = logging.getLogger(__name__)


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
    try:
        scenario = load_scenario(config)
        period = float(scenario.period)
        lockstep = all(bool(d.params.get("lockstep", True)) for d in scenario.drivers)
    except ConfigError:  # a config.toml that no longer loads: the log's own spacing
        period = float(np.median(np.diff(log["t"]))) if log.rows > 1 else 0.0
        lockstep = True
    frames = can_messages(directory / "can.log")  # a garbled trace fails before writing
    metadata = {}
    for name in ("metrics", "manifest"):
        file = directory / f"{name}.json"
        try:
            value = json.loads(file.read_text(encoding="utf-8")) if file.is_file() else None
        except (OSError, ValueError) as exc:
            log_.warning("%s is left out of the MCAP file: %s", file.name, exc)
            continue
        if isinstance(value, dict):
            metadata[name] = value
        elif value is not None:
            log_.warning("%s is left out of the MCAP file: not a JSON object", file.name)
    mcap = McapLog(path, log.signals, config.read_text())
    try:
        for row in range(log.rows):
            values = {s.name: log[s.name][row] for s in log.signals}
            mcap.append(float(log["t"][row]), values)
        mcap.add_can(frames, period, lockstep)
        mcap.finish(metadata)
    except BaseException:
        path.unlink(missing_ok=True)  # no partial file in the way of the next try
        raise
    return path
