"""Plant ``remote``: a plant served by ``handeye rig serve``, used as if it were here.

:class:`RemotePlant` is a :class:`~handeye_hal.plant.Plant` whose devices, ground truth and
scene capabilities are the served plant's, reached over a ZeroMQ DEALER socket. Every
device keeps its own checks here (a set-point out of range is refused before it is sent).

In lock-step mode, ops whose result nobody waits for (commands, ``step``) are queued and
go with the next op that needs an answer, in order, so a tick costs two round trips (the
plant's step with the next sensing; the commands with the ground truth the task judges),
one where the served plant's truth waits for its step (``Plant.truth_waits_for_step``:
the truth then comes with the readings), and the served plant sees the calls an
in-process plant would: the run is the in-process run, bit for bit. In real-time mode
commands go at once, the served plant runs on its own clock, and a reply that misses its
``deadline`` is counted late while the last readings stand in; :meth:`RemotePlant.report`
gives the counts for the run's manifest.

A server that does not answer within ``timeout`` seconds, answers garbage or speaks another
protocol version fails the run with one line (:class:`RemoteRigError`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.devices import Camera, Gripper, PressureValve, Robot
from handeye_hal.errors import ConfigError, HandeyeError
from handeye_hal.plant import DeviceSet, Plant, check_adjustment
from handeye_hal.remote import describe as wire_data
from handeye_hal.remote.link import RemoteRigError, RigBusyError, RigLink
from handeye_hal.signals import Signal
from handeye_hal.types import (
    CameraIntrinsics,
    CommandMode,
    Frame,
    JointCommand,
    JointLimits,
    JointState,
    PressureState,
    ValveStatus,
)

__all__ = ["RemotePlant", "RemoteRigError", "RigBusyError"]

log = logging.getLogger(__name__)


class RemotePlant(Plant):
    """A plant served by ``handeye rig serve`` at ``endpoint``.

    Parameters
    ----------
    endpoint : str
        The server's ZeroMQ endpoint (``tcp://HOST:PORT``).
    mode : str
        ``"lockstep"`` (the controller's ticks advance the plant; bit for bit the
        in-process run) or ``"realtime"`` (the plant runs on the server's clock).
    timeout : float
        Longest wait for an answer [s] before the run fails.
    deadline : float
        Real-time mode: longest wait for fresh readings [s]; a later reply is counted late
        and the last readings are used.
    """

    described_at_connection = True

    def __init__(self, *, endpoint: str = "tcp://127.0.0.1:5555",
                 mode: Literal["lockstep", "realtime"] = "lockstep", timeout: float = 5.0,
                 deadline: float = 0.01) -> None:
        if mode not in ("lockstep", "realtime"):
            raise ConfigError(f"expected 'lockstep' or 'realtime', got {mode!r}", path="mode")
        if not timeout > 0 or not deadline > 0:
            raise ConfigError(f"timeout ({timeout}) and deadline ({deadline}) must be > 0 s")
        self.mode, self.deadline = mode, deadline
        self._link = RigLink(endpoint, timeout)
        try:
            from handeye_hal import __version__
            about = self._link.call({"op": "hello", "client": f"handeye-hal {__version__}",
                                     "mode": mode})
            self._describe(about)
        except BaseException:
            self._link.close()  # the keep-alive too: nothing holds the rig
            raise

    def _describe(self, about: Mapping[str, Any]) -> None:
        """Take the hello answer: the served plant's description; start the keep-alive."""
        # heard while the controller is busy between requests (training, a plot); a
        # controller silent past the link's busy limit (hung) is lost all the same
        self._link.start_keepalive(float(about["master_timeout"]) / 4)
        self.served = str(about["plant"])
        """The registered name of the served plant."""
        self._stochastic = bool(about["stochastic"])
        self.truth_waits_for_step = bool(about["truth_waits_for_step"])
        self.scene = frozenset(map(str, about["scene"]))
        self.adjustable = MappingProxyType(wire_data.adjustable_from_wire(about["adjustable"]))
        self._signals = tuple(wire_data.signal_from_wire(s) for s in about["signals"])
        self._devices = self._make_devices(about["devices"])
        self._link.on_readings = self._take_frame
        self._sensed: dict[str, Any] | None = None
        self._truth: dict[str, FloatArray] | None = None  # sent with the readings
        self._frame: Frame | None = None
        self._closed = False

    def _make_devices(self, table: Mapping[str, Any]) -> DeviceSet:
        return DeviceSet(
            robot=_RemoteRobot(self, table["robot"]) if "robot" in table else None,
            camera=_RemoteCamera(self, table["camera"]) if "camera" in table else None,
            valves=_RemoteValves(self, table["valves"]) if "valves" in table else None,
            gripper=_RemoteGripper(self, table["gripper"]) if "gripper" in table else None)

    # -- what the served plant does ----------------------------------------------------------
    def queue(self, op: dict[str, Any], command: bool = False) -> None:
        """An op without a result: queued in lock-step (it goes with the next call), sent
        at once in real time. A ``command`` keeps the truth of a plant whose truth waits
        for its step."""
        self._sensed = None
        if not (command and self.truth_waits_for_step):
            self._truth = None
        if self.mode == "lockstep":
            self._link.queued.append(op)
        else:
            self._link.unawaited.add(self._link.send([op]))

    def call(self, op: dict[str, Any]) -> Any:
        self._sensed, self._truth = None, None
        return self._link.call(op)

    def sensed(self) -> dict[str, Any]:
        """Every device's reading now (one request for all, until anything else happens)."""
        if self._sensed is None:
            if self.mode == "lockstep":
                with_truth = self.truth_waits_for_step
                self._sensed = self._link.call({"op": "sense", "truth": with_truth})
                self._truth = self._sensed.get("truth")
            else:
                self._sensed = self._sense_by_deadline()
            self._take_frame(self._sensed)
        return self._sensed

    def _take_frame(self, readings: Mapping[str, Any]) -> None:
        """Keep the frame of ``readings`` (its image comes once, with its first answer)."""
        if "frame" in readings:
            self._frame = wire_data.frame_from_wire(readings["frame"], self._frame)

    def _sense_by_deadline(self) -> dict[str, Any]:
        """Real time: fresh readings if they come by the deadline, else the last ones (the
        first readings are always waited for)."""
        link = self._link
        request_id = link.send([{"op": "sense", "truth": False}])
        link.sensing.add(request_id)
        results = link.receive(request_id, self.deadline)
        if results is None and link.newest_readings is not None:
            link.late += 1
            return link.newest_readings[1]  # an earlier request's answer, late or not
        if results is None:  # the first readings are waited for
            results = link.receive(request_id, link.timeout)
        if results is None:
            raise RemoteRigError(f"the rig at {link.endpoint} did not answer sense within "
                                 f"{link.timeout:g} s")
        return results[-1]

    @property
    def frame(self) -> Frame:
        self.sensed()
        if self._frame is None:
            raise RemoteRigError("the served plant has no camera")
        return self._frame

    # -- Plant --------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.call({"op": "time"}))

    @property
    def devices(self) -> DeviceSet:
        return self._devices

    @property
    def stochastic(self) -> bool:
        return self._stochastic

    def reset(self, seed: int | None = None) -> None:
        self._frame = None
        self._link.newest_readings = None  # nothing of the last episode stands in
        self._link.sensing.clear()
        self.call({"op": "reset", "seed": seed})

    def step(self, dt: float) -> None:
        if self.mode == "lockstep":
            self.queue({"op": "step", "dt": float(dt)})
        # real time: the served plant keeps its own clock

    def get_state(self) -> dict[str, FloatArray]:
        return dict(self.call({"op": "get_state"}))

    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        self.call({"op": "set_state", "state": {k: np.asarray(v) for k, v in state.items()}})

    def signals(self) -> tuple[Signal, ...]:
        return self._signals

    def truth(self) -> dict[str, FloatArray]:
        if self._truth is not None:  # with the readings, and no step since
            return dict(self._truth)
        return dict(self.call({"op": "truth"}))

    def poses(self) -> dict[str, FloatArray]:
        return dict(self.call({"op": "poses"}))

    def adjust(self, name: str, value: float) -> None:
        check_adjustment(f"plant {self.served} (served)", self.adjustable, name, value)
        self.call({"op": "adjust", "name": name, "value": float(value)})

    # the scene capabilities, for the ones the served plant offers (``scene``)
    def place_object(self, x: float, y: float) -> None:
        self.call({"op": "call", "method": "place_object", "args": [float(x), float(y)]})

    def place_robot(self, q: FloatArray, dq: FloatArray | None = None,
                    acceleration: FloatArray | None = None) -> None:
        args = [np.asarray(q, float), None if dq is None else np.asarray(dq, float),
                None if acceleration is None else np.asarray(acceleration, float)]
        self.call({"op": "call", "method": "place_robot", "args": args})

    def place_hand(self, position: FloatArray) -> None:
        self.call({"op": "call", "method": "place_hand", "args": [np.asarray(position, float)]})

    def render_view(self) -> Frame:
        return wire_data.frame_from_wire(
            self.call({"op": "call", "method": "render_view", "args": []}), None)

    def view_point(self, pixel: tuple[float, float]) -> FloatArray:
        return np.asarray(self.call({"op": "call", "method": "view_point",
                                     "args": [np.asarray(pixel, float)]}))

    def image_position(self, points: FloatArray) -> FloatArray:
        return np.asarray(self.call({"op": "call", "method": "image_position",
                                     "args": [np.asarray(points, float)]}))

    def report(self) -> dict[str, Any]:
        trips = np.array(self._link.round_trips) if self._link.round_trips else np.zeros(1)
        return {"served": self.served, "endpoint": self._link.endpoint, "mode": self.mode,
                "requests": len(self._link.round_trips), "late": self._link.late,
                "round_trip_ms": {"median": float(np.median(trips) * 1e3),
                                  "p99": float(np.percentile(trips, 99) * 1e3),
                                  "max": float(trips.max() * 1e3)}}

    def close(self) -> None:
        """Send what is queued (the last tick's step), say bye, close; idempotent. A rig
        that is gone by then is only logged: the run's record matters more."""
        if self._closed:
            return
        self._closed = True
        try:
            super().close()
            self._link.call({"op": "bye"}, wait=min(self._link.timeout, 2.0))
        except HandeyeError as exc:
            log.warning("the rig did not take the goodbye: %s", exc)
        finally:
            self._link.close()


class _RemoteRobot(Robot):
    def __init__(self, plant: RemotePlant, table: Mapping[str, Any]) -> None:
        super().__init__(f"{table['name']} (served)")
        self._plant = plant
        self._names = tuple(map(str, table["joints"]))
        self._units = tuple(map(str, table["units"]))
        self._limits: JointLimits = wire_data.limits_from_wire(table)
        self._modes = frozenset(CommandMode(m) for m in table["modes"])

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._names

    @property
    def joint_units(self) -> tuple[str, ...]:
        return self._units

    @property
    def joint_limits(self) -> JointLimits:
        return self._limits

    @property
    def command_modes(self) -> frozenset[CommandMode]:
        return self._modes

    def _read_state(self) -> JointState:
        return wire_data.joints_from_wire(self._plant.sensed()["joints"])

    def _command(self, command: JointCommand) -> None:
        self._plant.queue({"op": "command", "mode": command.mode.value,
                           "values": command.values}, command=True)


class _RemoteCamera(Camera):
    def __init__(self, plant: RemotePlant, table: Mapping[str, Any]) -> None:
        super().__init__(f"{table['name']} (served)")
        self._plant = plant
        self._intrinsics: CameraIntrinsics = wire_data.intrinsics_from_wire(table)

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def _capture(self) -> Frame:
        return self._plant.frame


class _RemoteValves(PressureValve):
    def __init__(self, plant: RemotePlant, table: Mapping[str, Any]) -> None:
        super().__init__(f"{table['name']} (served)")
        self._plant = plant
        self._channels = tuple(map(str, table["channels"]))
        self._range = (float(table["low"]), float(table["high"]))
        self._bits = int(table["bits"])

    @property
    def channel_names(self) -> tuple[str, ...]:
        return self._channels

    @property
    def pressure_range(self) -> tuple[float, float]:
        return self._range

    @property
    def resolution_bits(self) -> int:
        return self._bits

    def _write_pressures(self, pressures: FloatArray) -> None:
        self._plant.queue({"op": "pressures", "values": pressures}, command=True)

    def _read_pressures(self) -> PressureState:
        return wire_data.pressures_from_wire(self._plant.sensed()["pressures"])

    def _status(self) -> ValveStatus:
        return wire_data.status_from_wire(self._plant.sensed()["status"])


class _RemoteGripper(Gripper):
    def __init__(self, plant: RemotePlant, table: Mapping[str, Any]) -> None:
        super().__init__(f"{table['name']} (served)")
        self._plant = plant

    @property
    def active(self) -> bool:
        return bool(self._plant.sensed()["gripper"])

    def _set_active(self, active: bool) -> None:
        self._plant.queue({"op": "gripper", "active": bool(active)}, command=True)

