"""``handeye rig serve``: one plant served to one controller at a time over ZeroMQ.

The server binds a ROUTER socket (``tcp://127.0.0.1:5555`` unless told otherwise) and
answers requests of the rig protocol (:mod:`handeye_hal.remote.wire`). The first client
that says ``hello`` is the master; another is refused while the master is heard from.
Two modes, chosen by the master's ``hello``:

- ``lockstep``: the plant advances only by the master's ``step`` ops, so a remote run is
  the in-process run, bit for bit;
- ``realtime``: the plant advances on the server's own clock (``step_period``); ``step``
  ops are ignored, and every op works on the state of now.

A master silent for ``master_timeout`` seconds is taken for lost: the plant goes to its
safe state (valves vented to their lowest pressure, joints held where they are or
stopped), keeps being stepped on the server's clock so the vent happens, and the next
client that says ``hello`` becomes the master.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from handeye_hal.errors import HandeyeError
from handeye_hal.plant import Plant
from handeye_hal.remote.describe import describe_plant, frame_to_wire, readings
from handeye_hal.remote.wire import (
    KEEPALIVE_SUFFIX,
    VERSION,
    WireError,
    check_request,
    decode,
    encode,
)
from handeye_hal.types import CommandMode, JointCommand

__all__ = ["RigServer", "SCENE_METHODS"]

log = logging.getLogger(__name__)

SCENE_METHODS = {"place_object": "place_object", "place_robot": "place_robot",
                 "place_hand": "place_hand",
                 "render_view": "render_view", "view_point": "project_view",
                 "image_position": "project_view"}
"""The scene methods a client may call, and the capability each belongs to."""

MODES = ("lockstep", "realtime")


class RigServer:
    """Serve ``plant`` (registered as ``name``) on ``endpoint``.

    Parameters
    ----------
    plant : Plant
        Built, not yet reset; the server owns it from now on and closes it.
    name : str
        The plant's registered name (told to clients).
    endpoint : str
        ZeroMQ endpoint to bind, ``tcp://127.0.0.1:5555`` by default (port 0: any free
        port; :attr:`endpoint` then names the one bound).
    master_timeout : float
        A master silent this long [s] is lost: safe state, and the next ``hello`` wins.
    step_period : float
        The server's own clock [s]: the plant's step in real-time mode and while orphaned.
    on_step : callable, optional
        Called with the plant after each of its steps, the lock held (the live view,
        :class:`~handeye_hal.remote.view.ServedView`).
    """

    def __init__(self, plant: Plant, name: str, endpoint: str = "tcp://127.0.0.1:5555", *,
                 master_timeout: float = 2.0, step_period: float = 0.005,
                 on_step: Callable[[Plant], None] | None = None) -> None:
        import zmq  # the rig's extra

        if not master_timeout > 0 or not step_period > 0:
            raise HandeyeError(f"master_timeout ({master_timeout} s) and step_period "
                               f"({step_period} s) must be > 0")
        self.plant, self.name = plant, name
        self._on_step = on_step
        self.master_timeout, self.step_period = master_timeout, step_period
        self._zmq = zmq
        self._context = zmq.Context()
        self._socket = self._context.socket(zmq.ROUTER)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.setsockopt(zmq.ROUTER_HANDOVER, 1)
        try:
            self._socket.bind(endpoint)
        except zmq.ZMQError as exc:
            self._socket.close()
            self._context.term()
            raise HandeyeError(f"cannot bind {endpoint}: {exc} (another rig server on that "
                               "port? choose another with --endpoint)") from exc
        self.endpoint = self._socket.getsockopt_string(zmq.LAST_ENDPOINT)
        self._lock = threading.RLock()  # the plant: requests and the real-time clock
        self._master: bytes | None = None
        self._mode = "lockstep"
        self._heard = 0.0
        self._last_sequence: int | None = None
        self._orphaned = False
        self._clock: threading.Thread | None = None
        self._clock_stop = threading.Event()
        self._clock_error: Exception | None = None  # a step that failed on the clock
        self._dropped: set[bytes] = set()  # masters lost for silence
        self._active = False
        self.on_master_gone: Callable[[], None] | None = None
        """Called when the master says goodbye or is lost (``--once`` stops then)."""
        self.counts = {"requests": 0, "refused": 0, "garbage": 0, "masters": 0, "lost": 0}
        """Requests answered, refused (busy), undecodable, masters seen, masters lost."""

    # -- the loop ---------------------------------------------------------------------------
    def serve(self, stop: threading.Event | None = None,
              ready: Callable[[str], None] | None = None) -> None:
        """Answer requests until ``stop`` is set (or forever); ``ready(endpoint)`` once
        listening."""
        stop = stop or threading.Event()
        poller = self._zmq.Poller()
        poller.register(self._socket, self._zmq.POLLIN)
        log.info("rig server for plant %s on %s", self.name, self.endpoint)
        if ready is not None:
            ready(self.endpoint)
        while not stop.is_set():
            if dict(poller.poll(50)).get(self._socket):
                identity, payload = self._receive()
                if identity is not None:
                    self._socket.send_multipart([identity, self._answer(identity, payload)])
            self._watch_master()

    def _receive(self) -> tuple[bytes | None, bytes]:
        parts = self._socket.recv_multipart()
        if len(parts) != 2:  # a ROUTER frame is [identity, message]
            self.counts["garbage"] += 1
            log.warning("a message of %d parts (expected one); ignored", len(parts) - 1)
            return None, b""
        return parts[0], parts[1]

    def _answer(self, identity: bytes, payload: bytes) -> bytes:
        request_id: int | None = None
        try:
            message = decode(payload)
            raw_id = message.get("id")
            request_id = raw_id if isinstance(raw_id, int) else None
            request_id, ops = check_request(message)
        except WireError as exc:
            self.counts["garbage"] += 1
            log.warning("refused a request: %s", exc)
            return encode({"id": request_id, "error": {"kind": "WireError", "op": None,
                                                       "message": str(exc)}})
        if any(op["op"] == "alive" for op in ops):
            if len(ops) > 1:
                self.counts["garbage"] += 1
                return encode({"id": request_id, "error": {
                    "kind": "WireError", "op": None,
                    "message": "alive comes alone, from the master's keep-alive socket"}})
            return self._alive(identity, request_id)
        if ops[0]["op"] == "hello":
            refusal = self._hello(identity, ops[0])
            if refusal is not None:
                return encode({"id": request_id, "error": refusal})
        elif identity != self._master:
            self.counts["refused"] += 1
            dropped = identity in self._dropped
            return encode({"id": request_id, "error": {
                "kind": "RemoteRigError", "op": 0, "message": (
                    f"this controller was silent for more than {self.master_timeout:g} s and "
                    "was dropped: the plant went to its safe state (raise the server's "
                    "--master-timeout for a controller that pauses longer)") if dropped else
                "this client is not the rig's master: begin with hello"}})
        if self._clock_error is not None:  # the plant failed on the server's clock
            error, self._clock_error = self._clock_error, None
            return encode({"id": request_id, "error": {
                "kind": type(error).__name__ if isinstance(error, HandeyeError)
                else "InternalError", "op": 0,
                "message": f"the plant failed on the server's clock: {error}"}})
        self._heard = time.monotonic()
        results: list[Any] = []
        try:
            with self._lock:
                for k, op in enumerate(ops):
                    try:
                        results.append(self._run(op))
                    except Exception as exc:
                        kind = type(exc).__name__ if isinstance(exc, HandeyeError) else \
                            "InternalError"
                        if kind == "InternalError":
                            log.exception("op %s failed", op["op"])
                        return encode({"id": request_id, "error": {
                            "kind": kind, "op": k, "message": f"{op['op']}: {exc}"}})
        finally:
            if self._master is None:  # a goodbye: the clock stops outside the lock it needs
                self._stop_clock()
        self.counts["requests"] += 1
        return encode({"id": request_id, "results": results})

    def _alive(self, identity: bytes, request_id: int | None) -> bytes:
        """The master's keep-alive, from its second socket (``<identity>.alive``): it is
        heard, so a controller busy longer than ``master_timeout`` between two requests
        (training, a plot) is not taken for dead while its process lives."""
        if self._master is None or identity != self._master + KEEPALIVE_SUFFIX:
            return encode({"id": request_id, "error": {
                "kind": "RemoteRigError", "op": 0,
                "message": "a keep-alive from a controller that is not the rig's master"}})
        self._heard = time.monotonic()
        return encode({"id": request_id, "results": [None]})

    def _hello(self, identity: bytes, op: Mapping[str, Any]) -> dict[str, Any] | None:
        """Take ``identity`` as master, or say why not."""
        if self._master is not None and identity != self._master:
            self.counts["refused"] += 1
            silent = time.monotonic() - self._heard
            return {"kind": "RigBusyError", "op": 0, "message": (
                f"the rig {self.name} on {self.endpoint} already has a controller (heard "
                f"{silent:.1f} s ago); one master at a time: stop it first, or wait "
                f"{self.master_timeout:g} s after it stopped")}
        if op["mode"] not in MODES:
            return {"kind": "ConfigError", "op": 0, "message": (
                f"mode {op['mode']!r}; expected one of {', '.join(MODES)}")}
        self._stop_clock()
        self._master, self._mode = identity, op["mode"]
        self._orphaned, self._last_sequence = False, None
        self.counts["masters"] += 1
        log.info("controller %s (%s) connected, %s", identity.hex(), op["client"], op["mode"])
        return None

    # -- the ops ----------------------------------------------------------------------------
    def _run(self, op: Mapping[str, Any]) -> Any:
        name, plant = op["op"], self.plant
        devices = plant.devices
        if name == "hello":
            self._activate()
            if self._mode == "realtime":
                self._start_clock()
            return {"protocol": VERSION, "master_timeout": self.master_timeout,
                    **describe_plant(plant, self.name)}
        if name == "reset":
            plant.reset(op["seed"])
            self._last_sequence = None
            return None
        if name == "step":
            if self._mode == "lockstep":
                self._step(float(op["dt"]))
            return None
        if name == "sense":
            out = readings(plant, self._last_sequence, op["truth"])
            if "frame" in out:
                self._last_sequence = int(out["frame"]["sequence"])
            return out
        if name == "command":
            robot = _present(devices.robot, "robot")
            robot.command(JointCommand(CommandMode(op["mode"]), op["values"]))
            return None
        if name == "pressures":
            _present(devices.valves, "valves").set_pressures(op["values"])
            return None
        if name == "gripper":
            _present(devices.gripper, "gripper").set_active(op["active"])
            return None
        if name == "truth":
            return {k: np.asarray(v) for k, v in plant.truth().items()}
        if name == "poses":
            return {k: np.asarray(v) for k, v in plant.poses().items()}
        if name == "time":
            return plant.time
        if name == "adjust":
            plant.adjust(op["name"], float(op["value"]))
            return None
        if name == "call":
            return self._call(op["method"], op["args"])
        if name == "get_state":
            return {k: np.asarray(v) for k, v in plant.get_state().items()}
        if name == "set_state":
            plant.set_state({str(k): np.asarray(v) for k, v in op["state"].items()})
            return None
        if name == "bye":
            log.info("controller %s said bye", (self._master or b"").hex())
            self._clock_stop.set()  # joined once the lock is released
            self._master = None
            if self.on_master_gone is not None:
                self.on_master_gone()
            return None
        raise WireError(f"op {name!r} is not served")  # check_request knows them all

    def _call(self, method: str, args: list[Any]) -> Any:
        capability = SCENE_METHODS.get(method)
        if capability is None or capability not in self.plant.scene:
            raise HandeyeError(f"the plant {self.name} offers no {method} (its scene "
                               f"capabilities: {', '.join(sorted(self.plant.scene)) or 'none'})")
        result = getattr(self.plant, method)(*args)
        if method == "render_view":
            return frame_to_wire(result)
        return None if result is None else np.asarray(result)

    # -- master, safe state and the server's clock -------------------------------------------
    def _activate(self) -> None:
        if self._active:
            return
        for device in self.plant.devices.present().values():
            device.activate()
        self._active = True

    def _watch_master(self) -> None:
        if self._master is None or time.monotonic() - self._heard <= self.master_timeout:
            return
        log.warning("controller %s silent for more than %g s: the plant goes to its safe "
                    "state, and the next controller may connect", self._master.hex(),
                    self.master_timeout)
        self.counts["lost"] += 1
        self._dropped.add(self._master)
        self._master = None
        with self._lock:
            self._safe_state()
        self._orphaned = True
        self._start_clock()  # the vent happens on the server's clock
        if self.on_master_gone is not None:
            self.on_master_gone()

    def _safe_state(self) -> None:
        """Valves vented to their lowest set-point, joints held or stopped."""
        devices = self.plant.devices
        try:
            if devices.valves is not None:
                low = devices.valves.pressure_range[0]
                devices.valves.set_pressures(np.full(devices.valves.n_channels, low))
            robot = devices.robot
            if robot is not None and robot.command_modes:
                q = robot.read_state().q
                limits = robot.joint_limits
                if CommandMode.POSITION in robot.command_modes:
                    robot.command(JointCommand(CommandMode.POSITION,
                                               np.clip(q, limits.lower, limits.upper)))
                else:
                    mode = next(m for m in (CommandMode.VELOCITY, CommandMode.ACCELERATION)
                                if m in robot.command_modes)
                    robot.command(JointCommand(mode, np.zeros(robot.n_joints)))
        except Exception:  # the safe state must be tried whole, and never stop the server
            log.exception("the safe state could not be reached in full")

    def _start_clock(self) -> None:
        if self._clock is not None and not self._clock.is_alive():
            self._clock = None  # it stopped on a failed step
        if self._clock is not None:
            return
        self._clock_stop.clear()
        self._clock = threading.Thread(target=self._tick, name="handeye-rig-clock",
                                       daemon=True)
        self._clock.start()

    def _stop_clock(self) -> None:
        if self._clock is None:
            return
        self._clock_stop.set()
        self._clock.join(timeout=5.0)
        self._clock = None

    def _tick(self) -> None:
        """Step the plant on the wall clock (real-time mode, or orphaned)."""
        period, deadline = self.step_period, time.monotonic()
        while not self._clock_stop.is_set():
            deadline += period
            with self._lock:
                try:
                    self._step(period)
                except Exception as exc:  # told to the master with its next request
                    log.exception("the plant failed to step on the server's clock; stopped")
                    self._clock_error = exc
                    return
            delay = deadline - time.monotonic()
            if delay > 0:
                self._clock_stop.wait(delay)
            else:  # behind: do not try to catch up in a burst
                deadline = time.monotonic()

    def _step(self, dt: float) -> None:
        self.plant.step(dt)
        if self._on_step is not None:
            self._on_step(self.plant)

    def close(self) -> None:
        """Stop the clock, close the socket and the plant; idempotent."""
        self._stop_clock()
        with contextlib.suppress(Exception):
            self._socket.close()
            self._context.term()
        self.plant.close()


def _present(device: Any, role: str) -> Any:
    if device is None:
        raise HandeyeError(f"the served plant has no {role}")
    return device
