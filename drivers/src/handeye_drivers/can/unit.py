"""The virtual servo-valve units: one CANopen node per joint, bound to a plant.

The device side speaks CANopen itself over a python-can bus (NMT slave, heartbeat producer
and consumer, expedited SDO server, SYNC-triggered PDOs, EMCY producer), so that every
frame it accepts or refuses is under its control: malformed or unexpected frames are
counted and ignored, never raised.

Lock-step mode: each SYNC first applies the newest set-points, advances the plant by one
period and then answers with the TPDOs, so a hardware-in-the-loop run is deterministic
and as fast as the bus allows. Real-time mode: the unit steps the plant on its own clock
and SYNC only samples the TPDOs.

The plant is bound through the core's interfaces only: its ``PressureValve`` (two
channels per joint) and its ``Robot`` (the encoders) plus ``Plant.step``.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from handeye_drivers.can import objects as od
from handeye_drivers.can.objects import ControlBit, State, StatusBit
from handeye_hal.errors import DeviceInitializationError, HandeyeError
from handeye_hal.plant import Plant

__all__ = ["ServoValveUnits"]

log = logging.getLogger(__name__)

SDO_ABORT_NO_OBJECT = 0x06020000
SDO_ABORT_READ_ONLY = 0x06010002
SDO_ABORT_RANGE = 0x06090030
SDO_ABORT_COMMAND = 0x05040001
SDO_ABORT_LENGTH = 0x06070010


@dataclass
class _Node:
    """State of one node (one joint)."""

    node_id: int
    joint: int
    values: dict[tuple[int, int], int] = field(default_factory=dict)
    nmt: str = "pre-operational"
    state: int = State.DISABLED
    status_flags: int = 0
    syncs_without_setpoint: int = 0
    last_control: int = 0


class ServoValveUnits:
    """N virtual servo-valve units on one bus, bound to a plant's valves and encoders.

    Parameters
    ----------
    plant : Plant
        Must offer a ``PressureValve`` with two channels per joint and a ``Robot``.
    bus : can.BusABC
    node_ids : list of int, optional
        One per joint (default 1..N).
    lockstep : bool
        Advance the plant by one period per SYNC (else on the unit's own clock).
    period : float
        Plant period per SYNC in lock-step mode, or the unit's own period [s].
    """

    def __init__(self, plant: Plant, bus: can.BusABC, *, node_ids: list[int] | None = None,
                 lockstep: bool = True, period: float = 0.02) -> None:
        devices = plant.devices
        if devices.valves is None or devices.robot is None:
            raise DeviceInitializationError("the servo-valve units need a plant with valves "
                                            "and encoders")
        self.plant = plant
        self.valves, self.robot = devices.valves, devices.robot
        n = self.robot.n_joints
        if self.valves.n_channels != 2 * n:
            raise DeviceInitializationError(f"expected two valve channels per joint, got "
                                            f"{self.valves.n_channels} for {n} joints")
        node_ids = node_ids or list(range(1, n + 1))
        if len(node_ids) != n or len(set(node_ids)) != n or not all(1 <= i <= 127
                                                                    for i in node_ids):
            raise DeviceInitializationError(f"expected {n} distinct node IDs in 1..127, got "
                                            f"{node_ids}")
        self.bus = bus
        self.lockstep = lockstep
        self.supply = self.valves.pressure_range[1]
        self.nodes = {nid: _Node(nid, j) for j, nid in enumerate(node_ids)}
        for node in self.nodes.values():
            for entry in od.OBJECTS:
                default = entry.default
                if isinstance(default, str):  # "$NODEID+0x..."
                    default = node.node_id + int(default.split("+")[1], 16)
                node.values[(entry.index, entry.subindex)] = int(default)
            node.values[(0x2002, 0)] = int(self.supply)
            node.values[(0x2004, 0)] = round(period * 1e6)
        self.malformed = 0
        self.unexpected = 0
        self.syncs = 0
        self._own_ids = {base + nid for nid in self.nodes for base in
                         (od.TPDO1_BASE, od.TPDO2_BASE, od.SDO_TX_BASE, od.HEARTBEAT_BASE,
                          od.EMCY_BASE)}
        self._master_seen = time.monotonic()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []
        self._last_heartbeat = 0.0
        self.valves.activate()
        self.robot.activate()

    # -- running ------------------------------------------------------------------------
    def start(self) -> None:
        """Send the boot-up messages and serve the bus in background threads."""
        for node in self.nodes.values():
            self._send(od.HEARTBEAT_BASE + node.node_id, b"\x00")  # boot-up
        self._threads = [threading.Thread(target=self._serve, name="valve-unit-rx",
                                          daemon=True),
                         threading.Thread(target=self._supervise, name="valve-unit-clock",
                                          daemon=True)]
        for thread in self._threads:
            thread.start()

    def stop(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)

    def close(self) -> None:
        self.stop()
        self.valves.close()
        self.robot.close()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                message = self.bus.recv(timeout=0.05)
            except (can.CanError, OSError) as exc:  # a bus error must not kill the unit
                log.warning("bus receive failed: %s", exc)
                time.sleep(0.05)
                continue
            if message is None:
                continue
            try:
                self.handle(message)
            except HandeyeError as exc:
                log.error("plant error while serving SYNC: %s", exc)
                for node in self.nodes.values():
                    self._fault(node, "rpdo_timeout", str(exc))
            except Exception:  # never let one frame crash the unit
                self.malformed += 1
                log.exception("frame %s could not be handled", message)

    def _supervise(self) -> None:
        """Own clock: heartbeats, the master's heartbeat, real-time plant steps."""
        period = self.period
        next_tick = time.monotonic()
        while not self._stop.wait(max(0.0, next_tick - time.monotonic())):
            next_tick += period
            now = time.monotonic()
            with self._lock:
                if not self.lockstep:
                    self._step_plant(period)
                self._check_master(now)
                if now - self._last_heartbeat >= self._heartbeat_time():
                    self._last_heartbeat = now
                    for node in self.nodes.values():
                        self._send(od.HEARTBEAT_BASE + node.node_id, bytes([_NMT_CODE[node.nmt]]))

    @property
    def period(self) -> float:
        first = next(iter(self.nodes.values()))
        return first.values[(0x2004, 0)] / 1e6

    def _heartbeat_time(self) -> float:
        first = next(iter(self.nodes.values()))
        return max(first.values[(0x1017, 0)], 10) / 1e3

    # -- frames ---------------------------------------------------------------------------
    def handle(self, message: can.Message) -> None:
        """Dispatch one received frame (public for tests)."""
        cob = message.arbitration_id
        data = bytes(message.data)
        if message.is_error_frame or message.is_remote_frame or message.is_extended_id:
            self.unexpected += 1
            return
        if cob in self._own_ids:
            return  # our own frames come back on some transports
        with self._lock:
            if cob == od.NMT:
                self._nmt(data)
            elif cob == od.SYNC:
                self._sync(data)
            elif cob == od.HEARTBEAT_BASE + od.MASTER_NODE_ID:
                self._master_seen = time.monotonic()
            elif cob - od.RPDO1_BASE in self.nodes:
                self._rpdo(self.nodes[cob - od.RPDO1_BASE], data)
            elif cob - od.SDO_RX_BASE in self.nodes:
                self._sdo(self.nodes[cob - od.SDO_RX_BASE], data)
            else:
                self.unexpected += 1

    def _nmt(self, data: bytes) -> None:
        if len(data) != 2:
            self._count_malformed()
            return
        command, target = data
        started = []
        for node in self.nodes.values():
            if target not in (0, node.node_id):
                continue
            if command == 0x01:
                if node.nmt != "operational":
                    started.append(node)
                node.nmt = "operational"
            elif command == 0x02:
                node.nmt = "stopped"
            elif command == 0x80:
                node.nmt = "pre-operational"
            elif command in (0x81, 0x82):
                node.nmt = "pre-operational"
                node.state, node.status_flags = State.DISABLED, 0
                self._send(od.HEARTBEAT_BASE + node.node_id, b"\x00")
            else:
                self._count_malformed()
        self._master_seen = time.monotonic()
        if started:
            self._transmit_tpdos(started)  # the host knows the state before the first SYNC

    def _rpdo(self, node: _Node, data: bytes) -> None:
        if len(data) != 6:
            self._count_malformed(node)
            return
        if node.nmt != "operational":
            return
        agonist, antagonist, control = struct.unpack("<hhH", data)
        node.syncs_without_setpoint = 0
        node.values[(0x6380, 1)], node.values[(0x6380, 2)] = agonist, antagonist
        self._control(node, control)

    def _control(self, node: _Node, control: int) -> None:
        rising = control & ~node.last_control
        node.last_control = control
        node.values[(0x6040, 0)] = control
        if node.state == State.FAULT:
            if rising & ControlBit.FAULT_RESET:
                node.state = State.DISABLED
                node.status_flags = 0
                node.syncs_without_setpoint = 0
                self._master_seen = time.monotonic()
                self._emcy(node, "reset")
            return
        if control & ControlBit.HOLD:
            node.state = State.HOLD
        elif control & ControlBit.ENABLE:
            node.state = State.ACTIVE
        else:
            node.state = State.DISABLED

    def _sync(self, data: bytes) -> None:
        if len(data) > 1:
            self._count_malformed()
            return
        self.syncs += 1
        for node in self.nodes.values():
            if node.nmt == "operational" and node.state == State.ACTIVE:
                node.syncs_without_setpoint += 1
                if node.syncs_without_setpoint > node.values[(0x2000, 0)]:
                    self._fault(node, "rpdo_timeout", "no set-point within the watchdog time")
                    node.status_flags |= StatusBit.WATCHDOG
        if self.lockstep:
            self._step_plant(self.period)
        self._transmit_tpdos()

    def _step_plant(self, period: float) -> None:
        pressures = np.empty(2 * len(self.nodes))
        current = self.valves.read_pressures().p
        for node in self.nodes.values():
            j = node.joint
            for k, sub in ((0, 1), (1, 2)):
                raw = node.values[(0x6380, sub)]
                clamped = min(max(raw, 0), od.COUNTS)
                flag = StatusBit.CLAMPED_AGONIST if k == 0 else StatusBit.CLAMPED_ANTAGONIST
                if clamped != raw and not node.status_flags & flag:
                    node.status_flags |= flag
                    self._emcy(node, "setpoint_clamped", bytes([sub]))
                elif clamped == raw:
                    node.status_flags &= ~flag
                if node.state == State.ACTIVE:
                    pressures[2 * j + k] = od.counts_to_pascal(clamped, self.supply)
                elif node.state == State.FAULT and node.values[(0x2001, 0)] == 1:
                    pressures[2 * j + k] = 0.0  # vent
                else:
                    pressures[2 * j + k] = current[2 * j + k]  # hold
        self.valves.set_pressures(np.clip(pressures, 0.0, self.supply))
        self.plant.step(period)

    def _transmit_tpdos(self, nodes: list[_Node] | None = None) -> None:
        pressures = self.valves.read_pressures().p
        angles = self.robot.read_state().q
        for node in nodes if nodes is not None else self.nodes.values():
            if node.nmt != "operational":
                continue
            j = node.joint
            actual = [od.pascal_to_counts(pressures[2 * j + k], self.supply) for k in (0, 1)]
            node.values[(0x6381, 1)], node.values[(0x6381, 2)] = actual
            position = od.radians_to_counts(float(angles[j]))
            node.values[(0x6004, 0)] = position
            status = self._status(node)
            self._send(od.TPDO1_BASE + node.node_id, struct.pack("<hhH", *actual, status))
            self._send(od.TPDO2_BASE + node.node_id, struct.pack("<i", position))

    def _status(self, node: _Node) -> int:
        status = node.state | node.status_flags
        if node.state == State.FAULT:
            status |= StatusBit.FAULT
        if self.malformed:
            status |= StatusBit.MALFORMED_SEEN
        node.values[(0x6041, 0)] = status
        return status

    def _check_master(self, now: float) -> None:
        for node in self.nodes.values():
            consumer = node.values[(0x1016, 1)]
            timeout = (consumer & 0xFFFF) / 1e3
            if (timeout and node.state in (State.ACTIVE, State.HOLD)
                    and now - self._master_seen > timeout):
                self._fault(node, "heartbeat_lost", "the master's heartbeat stopped")
                node.status_flags |= StatusBit.HEARTBEAT_LOST

    def _fault(self, node: _Node, reason: str, text: str) -> None:
        if node.state != State.FAULT:
            log.warning("node %d: %s -> FAULT", node.node_id, text)
            node.state = State.FAULT
            node.values[(0x1001, 0)] = 0x01
            self._emcy(node, reason)  # the safe state applies from the next plant step

    def _emcy(self, node: _Node, reason: str, extra: bytes = b"") -> None:
        code = od.EMCY_CODES[reason]
        register = 0 if reason == "reset" else 0x01
        payload = struct.pack("<HB", code, register) + extra.ljust(5, b"\x00")[:5]
        self._send(od.EMCY_BASE + node.node_id, payload)

    def _count_malformed(self, node: _Node | None = None) -> None:
        self.malformed += 1
        for n in self.nodes.values():
            n.values[(0x2003, 0)] = self.malformed
        if node is not None and self.malformed == 1:
            self._emcy(node, "pdo_length")

    def _sdo(self, node: _Node, data: bytes) -> None:
        if len(data) != 8:
            self._count_malformed(node)
            return
        command = data[0]
        index, sub = struct.unpack_from("<HB", data, 1)
        entry = next((o for o in od.OBJECTS if o.index == index and o.subindex == sub), None)
        header = data[1:4]
        if entry is None:
            return self._sdo_abort(node, header, SDO_ABORT_NO_OBJECT)
        if command == 0x40:  # upload request
            if (index, sub) == (0x6041, 0):
                self._status(node)
            value = node.values[(index, sub)]
            size = entry.size
            raw = value.to_bytes(size, "little", signed=entry.signed)
            response = bytes([0x43 | ((4 - size) << 2)]) + header + raw.ljust(4, b"\x00")
            return self._send(od.SDO_TX_BASE + node.node_id, response)
        if command & 0xE0 == 0x20:  # download
            if entry.access != "rw":
                return self._sdo_abort(node, header, SDO_ABORT_READ_ONLY)
            size = 4 - ((command >> 2) & 0x3) if command & 0x1 else 4
            if command & 0x1 and size != entry.size:
                return self._sdo_abort(node, header, SDO_ABORT_LENGTH)
            value = int.from_bytes(data[4:4 + entry.size], "little", signed=entry.signed)
            if (entry.low is not None and value < entry.low) or (
                    entry.high is not None and value > entry.high):
                return self._sdo_abort(node, header, SDO_ABORT_RANGE)
            if (index, sub) == (0x6040, 0):
                self._control(node, value)
            else:
                node.values[(index, sub)] = value
            if (index, sub) == (0x1016, 1):
                # The consumer time counts from its configuration, not from the unit's start:
                # a host that connects later than the timeout would otherwise fault the unit
                # between enabling it and its first heartbeat.
                self._master_seen = time.monotonic()
            return self._send(od.SDO_TX_BASE + node.node_id, bytes([0x60]) + header + bytes(4))
        return self._sdo_abort(node, header, SDO_ABORT_COMMAND)

    def _sdo_abort(self, node: _Node, header: bytes, code: int) -> None:
        self._send(od.SDO_TX_BASE + node.node_id, bytes([0x80]) + header
                   + struct.pack("<I", code))

    def _send(self, cob: int, data: bytes) -> None:
        try:
            self.bus.send(can.Message(arbitration_id=cob, data=data, is_extended_id=False))
        except (can.CanError, OSError) as exc:
            log.warning("bus send of 0x%03X failed: %s", cob, exc)

    def state_of(self, node_id: int) -> str:
        return State.NAMES[self.nodes[node_id].state]


_NMT_CODE = {"pre-operational": 0x7F, "operational": 0x05, "stopped": 0x04}


def describe(units: ServoValveUnits) -> dict[str, Any]:
    """A summary for logs: states, counters."""
    return {"states": {nid: units.state_of(nid) for nid in units.nodes},
            "syncs": units.syncs, "malformed": units.malformed, "unexpected": units.unexpected}
