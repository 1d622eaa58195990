"""The host's bus: any python-can bus, hardened, and with the traffic trace on it.

:class:`TolerantBus` wraps the bus the host opened (with its ``bus_options`` passed
through unchanged). It skips what is no CAN frame — a stray datagram on
``udp_multicast`` makes python-can raise, which would stop canopen's receive thread and
with it the run — counting each, and it writes every frame it sends and receives to the
traffic trace, in any format python-can writes (by the file's suffix: ``.log`` candump,
``.asc``, ``.blf``, ``.trc``, ``.csv``, ...), without opening a second bus on the channel.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import can

__all__ = ["TRACE_SUFFIXES", "TolerantBus"]

log = logging.getLogger(__name__)

TRACE_SUFFIXES = (".log", ".asc", ".blf", ".trc", ".csv", ".txt")
"""Trace formats python-can writes, by suffix."""


class TolerantBus(can.BusABC):
    """A wrapper around ``inner`` that survives undecodable frames and traces traffic."""

    def __init__(self, inner: can.BusABC) -> None:
        self.inner = inner
        self.undecodable = 0
        self._trace: can.Listener | None = None
        self._trace_lock = threading.Lock()
        super().__init__(channel=getattr(inner, "channel_info", "wrapped"))
        self.channel_info = getattr(inner, "channel_info", "wrapped")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        try:
            message = self.inner.recv(timeout)
        except can.CanOperationError as exc:  # a datagram that is no CAN frame: skip it
            self.undecodable += 1
            if self.undecodable == 1:
                log.warning("an undecodable frame on the bus (%s); such are counted and "
                            "skipped", exc)
            return None, False
        if message is not None:
            self._record(message)
        return message, False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.inner.send(msg, timeout)
        if not msg.timestamp:
            msg.timestamp = time.time()
        self._record(msg)

    def start_trace(self, path: Path) -> None:
        """Write the traffic from now on into ``path`` (its suffix picks the format)."""
        with self._trace_lock:
            if self._trace is None:
                self._trace = can.Logger(str(path))

    def stop_trace(self) -> None:
        with self._trace_lock:
            if self._trace is not None:
                self._trace.stop()
                self._trace = None

    def _record(self, message: can.Message) -> None:
        with self._trace_lock:
            if self._trace is not None:
                self._trace.on_message_received(message)

    def shutdown(self) -> None:
        self.stop_trace()
        super().shutdown()
        self.inner.shutdown()
