"""The host's bus: any python-can bus, hardened, and with the traffic trace on it.

:class:`TolerantBus` wraps the bus the host opened (with its ``bus_options`` passed
through unchanged). It

- skips what is no CAN frame (a stray datagram on ``udp_multicast`` makes python-can
  raise, which would stop canopen's receive thread and with it the run), counting each;
- passes on only the identifiers the host listens to (``accept``: the nodes' TPDOs,
  heartbeats, EMCYs and SDO answers) and counts and skips the rest before anything else
  is done with them, so a flood on other identifiers, up to what a 1 Mbit/s bus carries,
  does not slow the host's cycle; its own frames that some transports echo back are
  skipped the same way;
- writes every frame it sends and every frame it passes on to the traffic trace once,
  marked with its direction (``Rx``/``Tx``), stamped in order (never backwards), in any
  format python-can writes (by the file's suffix: ``.log`` candump, ``.asc``, ``.blf``,
  ``.trc``, ``.csv``, ...), from the bus's opening on: the frames before the trace file
  is known (the start-up NMT and SDO configuration) are kept and written first.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterable
from pathlib import Path

import can

__all__ = ["TRACE_SUFFIXES", "TolerantBus"]

log = logging.getLogger(__name__)

TRACE_SUFFIXES = (".log", ".asc", ".blf", ".trc", ".csv", ".txt")
"""Trace formats python-can writes, by suffix."""

_EARLY_FRAMES = 100_000
"""Most frames kept for the trace before its file is known (a start-up is a few hundred)."""


class TolerantBus(can.BusABC):
    """A wrapper around ``inner`` that survives undecodable frames, passes on only the
    ``accept``-ed identifiers and traces traffic."""

    def __init__(self, inner: can.BusABC, accept: Iterable[int] | None = None) -> None:
        self.inner = inner
        self.undecodable = 0
        self.skipped = 0
        """Frames on identifiers the host does not listen to, counted and dropped."""
        self.accept = frozenset(accept) if accept is not None else None
        self._trace: can.Listener | None = None
        self._early: list[can.Message] | None = []
        self._last_stamp = 0.0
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
        if message is None:
            return None, False
        if self.accept is not None and message.arbitration_id not in self.accept:
            self.skipped += 1  # before the trace and canopen's dispatch: cheap under a flood
            if self.skipped == 1:
                log.info("a frame on 0x%03X, which the host does not listen to; such are "
                         "counted and skipped", message.arbitration_id)
            return None, False
        self._record(message, received=True)
        return message, False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.inner.send(msg, timeout)
        self._record(msg, received=False)

    def start_trace(self, path: Path) -> None:
        """Write the traffic into ``path`` (its suffix picks the format): the frames since
        the bus was opened, then every frame as it goes."""
        with self._trace_lock:
            if self._trace is None:
                self._trace = can.Logger(str(path))
                for message in self._early or ():
                    self._trace.on_message_received(message)
                self._early = None

    def stop_trace(self) -> None:
        with self._trace_lock:
            if self._trace is not None:
                self._trace.stop()
                self._trace = None

    def _record(self, message: can.Message, *, received: bool) -> None:
        with self._trace_lock:
            if self._trace is None and self._early is None:
                return  # the trace was stopped
            # one clock for both directions, in the order the frames were seen: the
            # transports' own stamps come from other clocks (a sender's, a kernel's)
            stamp = max(time.time(), self._last_stamp)
            self._last_stamp = stamp
            copy = can.Message(timestamp=stamp, arbitration_id=message.arbitration_id,
                               is_extended_id=message.is_extended_id,
                               is_remote_frame=message.is_remote_frame,
                               is_error_frame=message.is_error_frame,
                               dlc=message.dlc, data=bytes(message.data), is_rx=received,
                               channel=message.channel)
            if self._trace is not None:
                self._trace.on_message_received(copy)
            elif self._early is not None and len(self._early) < _EARLY_FRAMES:
                self._early.append(copy)

    def shutdown(self) -> None:
        self.stop_trace()
        super().shutdown()
        self.inner.shutdown()
