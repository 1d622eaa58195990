"""The controller's end of the rig protocol: numbered requests on a ZeroMQ DEALER socket.

:class:`RigLink` sends ops (queued ones first), waits for the answer with a timeout, reads
late answers (a real-time sensing answer still becomes the newest readings) and raises the
server's errors as this side's classes (:data:`REMOTE_ERRORS`).
"""

from __future__ import annotations

import contextlib
import threading
import time
import uuid
from collections.abc import Callable
from typing import Any

from handeye_hal import errors
from handeye_hal.errors import DeviceError, HandeyeError
from handeye_hal.remote.wire import KEEPALIVE_SUFFIX, WireError, decode, encode

__all__ = ["BUSY_LIMIT", "REMOTE_ERRORS", "RemoteRigError", "RigBusyError", "RigLink"]

BUSY_LIMIT = 30.0
"""Longest time [s] without a request for which the keep-alive still says the controller
lives: a controller busier than that (hung) is lost after the server's timeout."""


class RemoteRigError(DeviceError):
    """The served rig did not answer in time, answered garbage, or refused a request."""


class RigBusyError(RemoteRigError):
    """The served rig already has a controller (one master at a time)."""


REMOTE_ERRORS: dict[str, type[HandeyeError]] = {
    name: getattr(errors, name) for name in (
        "ConfigError", "DeviceError", "DeviceOperationError", "DeviceStateError",
        "DeviceTimeoutError", "SafetyLimitError", "SimulationDivergedError", "UsageError")}
REMOTE_ERRORS.update(RemoteRigError=RemoteRigError, RigBusyError=RigBusyError)
"""The server's error kinds raised here as themselves (any other: RemoteRigError)."""


class RigLink:
    """The controller's end of the rig protocol: numbered requests on a DEALER socket."""

    def __init__(self, endpoint: str, timeout: float) -> None:
        import zmq  # the rig's extra

        self._zmq = zmq
        self.endpoint, self.timeout = endpoint, timeout
        self._context = zmq.Context()
        self._socket = self._context.socket(zmq.DEALER)
        self._socket.setsockopt(zmq.LINGER, 0)
        # our own identity, so a reconnect (a link that dropped for a moment) is still
        # the master and not a stranger to the server
        self._identity = uuid.uuid4().bytes
        self._socket.setsockopt(zmq.ROUTING_ID, self._identity)
        self._socket.connect(endpoint)
        self._keepalive: threading.Thread | None = None
        self._keepalive_stop = threading.Event()
        self._last_request = time.monotonic()
        self._next_id = 0
        self.queued: list[dict[str, Any]] = []
        self.unawaited: set[int] = set()
        """Requests sent without waiting (real-time commands): their answers are read as
        they come, an error among them raised then."""
        self.late = 0
        """Replies that came after their deadline (real-time mode)."""
        self.sensing: set[int] = set()
        """Sensing requests (real-time mode) whose answers are still awaited."""
        self.newest_readings: tuple[int, Any] | None = None
        """The newest sensing answer, with its request id (a late answer still counts)."""
        self.on_readings: Callable[[Any], None] | None = None
        """Given every sensing answer as it is read, late or not (the frame cache)."""
        self.round_trips: list[float] = []
        """Wall time of each answered request's round trip [s], late answers included
        (timed when they are read)."""
        self._sent_at: dict[int, float] = {}

    def send(self, ops: list[dict[str, Any]]) -> int:
        """Send the queued ops and ``ops``; the request's id."""
        ops, self.queued = [*self.queued, *ops], []
        self._next_id += 1
        try:
            self._socket.send(encode({"id": self._next_id, "ops": ops}), self._zmq.NOBLOCK)
        except self._zmq.ZMQError as exc:
            raise RemoteRigError(f"cannot send to the rig at {self.endpoint}: {exc}") from exc
        self._sent_at[self._next_id] = time.perf_counter()
        self._last_request = time.monotonic()
        return self._next_id

    def receive(self, request_id: int, wait: float) -> list[Any] | None:
        """The results of request ``request_id``, or None when none came within ``wait``
        seconds. Answers to earlier requests read meanwhile are not returned (a late
        sensing answer still becomes :attr:`newest_readings`)."""
        end = time.monotonic() + wait
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return None
            # whole milliseconds only: below one, look without waiting until the end
            if not self._socket.poll(int(left * 1000)):
                continue
            try:
                reply = decode(self._socket.recv(self._zmq.NOBLOCK))
            except WireError as exc:
                raise RemoteRigError(f"the rig at {self.endpoint} answered something this "
                                     f"side cannot read: {exc}") from exc
            got = reply.get("id")
            sent = self._sent_at.pop(got, None) if isinstance(got, int) else None
            if sent is not None:
                self.round_trips.append(time.perf_counter() - sent)
            error = reply.get("error")
            if error is not None and (got == request_id or got in self.unawaited or
                                      got is None):
                kind = REMOTE_ERRORS.get(str(error.get("kind")), RemoteRigError)
                raise kind(f"the rig at {self.endpoint}: {error.get('message')}")
            if got in self.unawaited:  # a command's acknowledgement
                self.unawaited.discard(got)
                continue
            if not isinstance(got, int) or got > request_id:
                raise RemoteRigError(f"the rig at {self.endpoint} answered request {got!r} "
                                     f"to request {request_id}")
            results = reply.get("results")
            if not isinstance(results, list):
                raise RemoteRigError(f"the rig at {self.endpoint} answered without results")
            if got in self.sensing:
                self.sensing.discard(got)
                if self.on_readings is not None:  # its frame's image comes only once
                    self.on_readings(results[-1])
                if self.newest_readings is None or got > self.newest_readings[0]:
                    self.newest_readings = (got, results[-1])
            if got == request_id:
                return results
            # an answer we stopped waiting for (counted late then): keep reading

    def call(self, op: dict[str, Any], wait: float | None = None) -> Any:
        """Send the queue and ``op``; ``op``'s result (the queue's are None)."""
        request_id = self.send([op])
        results = self.receive(request_id, self.timeout if wait is None else wait)
        if results is None:
            raise RemoteRigError(
                f"the rig at {self.endpoint} did not answer {op['op']} within "
                f"{self.timeout if wait is None else wait:g} s (is `handeye rig serve` "
                "running there, and reachable?)")
        return results[-1]

    def start_keepalive(self, interval: float) -> None:
        """Tell the server every ``interval`` seconds that this controller lives, from a
        thread with a socket of its own (identity: ours + ``.alive``), until :meth:`close`,
        while the last request is at most :data:`BUSY_LIMIT` old."""
        if self._keepalive is not None:
            return
        self._keepalive = threading.Thread(target=self._keep_alive, args=(interval,),
                                           name="handeye-rig-keepalive", daemon=True)
        self._keepalive.start()

    def _keep_alive(self, interval: float) -> None:
        zmq = self._zmq
        socket = self._context.socket(zmq.DEALER)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.ROUTING_ID, self._identity + KEEPALIVE_SUFFIX)
        socket.connect(self.endpoint)
        try:
            while not self._keepalive_stop.wait(interval):
                if time.monotonic() - self._last_request > BUSY_LIMIT:
                    continue  # hung, not busy: let the server take it for lost
                with contextlib.suppress(zmq.Again):  # a queue full in an outage: next time
                    socket.send(encode({"id": 0, "ops": [{"op": "alive"}]}), zmq.NOBLOCK)
                while socket.poll(0):  # the answers only say it was heard
                    socket.recv(zmq.NOBLOCK)
        finally:
            socket.close()

    def close(self) -> None:
        self._keepalive_stop.set()
        if self._keepalive is not None:
            self._keepalive.join(timeout=5.0)
        self._socket.close()
        self._context.term()
