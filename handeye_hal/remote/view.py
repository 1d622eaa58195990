"""``handeye rig serve --live``: the served plant seen from the computer at the robot.

Simderella's bemmel drew the arm from the stream of link matrices simmel sent to every
viewer. Here the rig server hands every step of its plant to a :class:`ServedView`, which
records, at most once per ``period`` of the plant's time, its ground truth (as
``truth.<name>`` on ``/signals``), its camera's newest frame (``/camera``, where the plant
has a camera), its poses (``/tf``) and the arm drawn from its links (``/arm``) to an MCAP
file through the writer process that also serves them live over the Foxglove WebSocket
protocol: the same topics and schemas as a run's ``run.mcap`` and ``handeye run --live``.
Each reset starts the plant's time again; the file's log time then starts again too.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

from handeye_hal.devices import Camera
from handeye_hal.lifecycle import LifecycleState
from handeye_hal.mcap_log import McapLog
from handeye_hal.plant import Plant

__all__ = ["ServedView"]

log = logging.getLogger(__name__)


class ServedView:
    """Streams a served plant's truth, frames and poses (see the module's docstring).

    Parameters
    ----------
    plant : Plant
    path : Path
        The MCAP file written beside the live stream.
    live : str
        ``HOST:PORT`` of the live view (port 0: any free port; :attr:`live_url` names it).
    config : str
        The served ``[plant]`` table (TOML), the file's ``config`` metadata.
    period : float
        Least plant time between two recorded steps [s] (the OSCAR camera's 40 ms).
    """

    def __init__(self, plant: Plant, path: Path, live: str, config: str = "",
                 period: float = 0.04) -> None:
        if not period > 0:
            raise ValueError(f"period must be > 0 s, got {period}")
        signals = [dataclasses.replace(s, name=f"truth.{s.name}") for s in plant.signals()]
        self._log = McapLog(path, signals, config, live=live)
        self.live_url = self._log.live_url
        """``ws://HOST:PORT`` of the live view."""
        self.period = period
        self._next = 0.0
        self._last = -1.0
        self.recorded = 0
        """Steps recorded so far."""
        self.failed: str | None = None
        """Why the view stopped, if it did."""

    def on_step(self, plant: Plant) -> None:
        """After each step of the plant (the server holds its lock). A view that fails (its
        writer died) is logged once and switched off: it never stops the plant's clock,
        nor the vent of its safe state."""
        if self.failed is not None:
            return
        try:
            self._record(plant)
        except Exception as exc:
            self.failed = str(exc)
            log.error("the live view stopped: %s; the rig goes on without it", exc)

    def _record(self, plant: Plant) -> None:
        t = plant.time
        if t < self._last:  # a reset: the plant's time starts again
            self._next = t
        self._last = t
        if t + 1e-9 < self._next:
            return
        self._next = t + self.period
        values: dict[str, Any] = {f"truth.{k}": v for k, v in plant.truth().items()}
        self._log.append(t, values, _newest_frame(plant.devices.camera), plant.poses())
        self.recorded += 1

    def close(self, report: dict[str, Any]) -> None:
        """Finish the file with ``report`` (the server's counts) as its ``served``
        metadata (a failed view's writer is reaped, its error logged)."""
        try:
            self._log.finish({"served": report})
        except OSError as exc:
            log.error("the live view's recording could not be finished: %s", exc)


def _newest_frame(camera: Camera | None) -> Any:
    if camera is None or camera.lifecycle_state is not LifecycleState.ACTIVE:
        return None
    return camera.capture()
