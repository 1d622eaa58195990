"""The virtual servo-valve units: one CANopen node per joint (or chamber), bound to a plant.

The unit reads every frame from a python-can bus itself and dispatches it: NMT, SYNC, the
configured master's heartbeat (the only thing that feeds its watchdog), RPDOs, and SDO
requests, which canopen's SDO server answers (:mod:`~handeye_drivers.can.node`). What it
cannot use is counted and ignored, never raised: malformed frames (EMCY 0x8210 from each
node at its first), unexpected ones, and datagrams that are no CAN frame at all. In
lock-step mode each SYNC applies the newest set-points, advances the plant by one period
(:class:`~handeye_drivers.can.binding.PlantBinding`) and answers with the TPDOs; in
real-time mode the unit steps the plant on its own clock. The rules it keeps, with the
tests that prove them, are in docs/can-protocol.md.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from typing import Any

import can
import canopen

from handeye_drivers.can import objects as od
from handeye_drivers.can.binding import PlantBinding
from handeye_drivers.can.node import Node
from handeye_drivers.can.objects import State, StatusBit
from handeye_hal.errors import DeviceInitializationError, HandeyeError
from handeye_hal.plant import Plant

__all__ = ["ServoValveUnits"]

log = logging.getLogger(__name__)

_NMT_CODE = {"pre-operational": 0x7F, "operational": 0x05, "stopped": 0x04}


class ServoValveUnits:
    """N virtual servo-valve units on one bus, bound to a plant's valves and encoders.

    Parameters
    ----------
    plant : Plant
        Must offer a ``PressureValve``: with a ``Robot``, two channels per joint (one
        unit per joint); without, one unit per channel (:mod:`~handeye_drivers.can.binding`).
    bus : can.BusABC
    node_ids : list of int, optional
        One per unit (default 1..N).
    lockstep : bool
        Advance the plant by one period per SYNC (else on the unit's own clock).
    period : float
        Plant period per SYNC in lock-step mode, or the unit's own period [s].
    reset_seed : int, optional
        The seed an NMT reset of every node resets the plant with (the one it was reset
        with before serving); None leaves the plant as it is.
    """

    def __init__(self, plant: Plant, bus: can.BusABC, *, node_ids: list[int] | None = None,
                 lockstep: bool = True, period: float = 0.02,
                 reset_seed: int | None = None) -> None:
        self.plant = plant
        self.binding = PlantBinding(plant)
        n = self.binding.units
        node_ids = node_ids or list(range(1, n + 1))
        if len(node_ids) != n or len(set(node_ids)) != n or not all(
                1 <= i < od.MASTER_NODE_ID for i in node_ids):
            raise DeviceInitializationError(f"expected {n} distinct node IDs in 1..126 (127 is "
                                            f"the host's), got {node_ids}")
        self.bus = bus
        self.lockstep = lockstep
        self.reset_seed = reset_seed
        self.supply = self.binding.supply
        self._period = period
        self.network = canopen.Network(bus)  # no notifier: frames are dispatched here
        self.malformed = self.unexpected = self.garbage = 0
        self.nodes = {nid: Node(nid, j, self.network, self._controlled,
                                lambda: self.malformed > 0)
                      for j, nid in enumerate(node_ids)}
        for node in self.nodes.values():
            self._configure_defaults(node)
        self.syncs = 0
        self._first_id = node_ids[0]  # all nodes share period, heartbeat, master
        self._own_ids = {base + nid for nid in self.nodes for base in
                         (od.TPDO1_BASE, od.TPDO2_BASE, od.SDO_TX_BASE, od.HEARTBEAT_BASE,
                          od.EMCY_BASE)}
        self._master_seen: float | None = None  # monitoring starts with a heartbeat
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []
        self._last_heartbeat = 0.0
        self.binding.activate()

    def _configure_defaults(self, node: Node) -> None:
        node.values[(0x2002, 0)] = int(self.supply)
        node.values[(0x2004, 0)] = round(self._period * 1e6)
        # the counters count since the unit started, across resets
        for index, count in ((0x2003, self.malformed), (0x2005, self.unexpected),
                             (0x2006, self.garbage)):
            node.values[(index, 0)] = count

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
        self.binding.close()

    def _serve(self) -> None:
        errors = 0
        while not self._stop.is_set():
            try:
                message = self.bus.recv(timeout=0.05)
                errors = 0
            except can.CanOperationError as exc:  # a datagram that is no CAN frame
                self.garbage += 1
                self._count_in_od(0x2006, self.garbage)
                if self.garbage == 1:
                    log.warning("an undecodable frame on the bus (%s); such are counted "
                                "and skipped", exc)
                errors += 1
                if errors > 1000:  # the bus itself is failing, not one sender
                    time.sleep(0.01)
                continue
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
                self._count_malformed(None)
                log.exception("frame %s could not be handled", message)

    def _supervise(self) -> None:
        """Own clock: heartbeats, the master's heartbeat, real-time plant steps (in
        lock-step mode too once the master is lost: no SYNC would bring the plant to its
        safe state then)."""
        next_tick = time.monotonic()
        while not self._stop.wait(max(0.0, next_tick - time.monotonic())):
            next_tick += self.period
            now = time.monotonic()
            with self._lock:
                if not self.lockstep or self._orphaned(now):
                    self._step_plant(self.period)
                    self._refresh_actual_values()
                self._check_master(now)
                if now - self._last_heartbeat >= self._heartbeat_time():
                    self._last_heartbeat = now
                    for node in self.nodes.values():
                        self._send(od.HEARTBEAT_BASE + node.node_id,
                                   bytes([_NMT_CODE[node.nmt]]))

    @property
    def period(self) -> float:
        return self.nodes[self._first_id].values[(0x2004, 0)] / 1e6

    def _heartbeat_time(self) -> float:
        return max(self.nodes[self._first_id].values[(0x1017, 0)], 10) / 1e3

    # -- frames ---------------------------------------------------------------------------
    def handle(self, message: can.Message) -> None:
        """Dispatch one received frame (public for tests)."""
        cob = message.arbitration_id
        data = bytes(message.data)
        if message.is_error_frame or message.is_remote_frame or message.is_extended_id:
            self._count_unexpected()
            return
        if cob in self._own_ids:
            return  # our own frames come back on some transports
        with self._lock:
            if cob == od.NMT:
                self._nmt(data)
            elif cob == od.SYNC:
                self._sync(data)
            elif cob == od.HEARTBEAT_BASE + self.nodes[self._first_id].master[0]:
                self._master_heartbeat(data)
            elif cob - od.RPDO1_BASE in self.nodes:
                self._rpdo(self.nodes[cob - od.RPDO1_BASE], data)
            elif cob - od.SDO_RX_BASE in self.nodes:
                self._sdo(self.nodes[cob - od.SDO_RX_BASE], cob, data, message.timestamp)
            else:
                self._count_unexpected()

    def _master_heartbeat(self, data: bytes) -> None:
        """The configured master's heartbeat: the only thing that feeds the watchdog."""
        if len(data) != 1:
            self._count_malformed(None)
            return
        self._master_seen = time.monotonic()

    def _nmt(self, data: bytes) -> None:
        if len(data) != 2 or data[0] not in (0x01, 0x02, 0x80, 0x81, 0x82):
            self._count_malformed(None)
            return
        command, target = data
        addressed = [n for n in self.nodes.values() if target in (0, n.node_id)]
        if command == 0x81 and len(addressed) == len(self.nodes):
            self._reset_application()
            return
        started = []
        for node in addressed:
            if command == 0x01:
                if node.nmt != "operational":
                    started.append(node)
                node.nmt = "operational"
            elif command in (0x02, 0x80):
                node.nmt = "stopped" if command == 0x02 else "pre-operational"
                if node.state != State.FAULT:  # a fault stays until it is reset
                    node.state = State.DISABLED  # no commands now: hold the pressures
            else:  # a reset of some nodes only: their communication and state
                node.reset()
                self._configure_defaults(node)
                self._send(od.HEARTBEAT_BASE + node.node_id, b"\x00")
        if started:
            self._transmit_tpdos(started)  # the host knows the state before the first SYNC

    def _reset_application(self) -> None:
        """NMT reset node for every node: the power-on state, the plant's included."""
        log.info("NMT reset of every node: the power-on state again")
        if self.reset_seed is not None:
            self.plant.reset(self.reset_seed)
        self._master_seen = None
        for node in self.nodes.values():
            node.reset()
            self._configure_defaults(node)
            self._send(od.HEARTBEAT_BASE + node.node_id, b"\x00")  # boot-up

    def _controlled(self, node: Node) -> None:
        """After a control word: a fault reset clears the error register and says so."""
        if node.values[(0x1001, 0)] and node.state != State.FAULT:
            node.values[(0x1001, 0)] = 0
            self._emcy(node, "reset")

    def _rpdo(self, node: Node, data: bytes) -> None:
        if len(data) != 6:
            self._count_malformed(node)
            return
        if node.nmt != "operational":
            return
        agonist, antagonist, control = struct.unpack("<hhH", data)
        node.syncs_without_setpoint = 0
        node.values[(0x6380, 1)], node.values[(0x6380, 2)] = agonist, antagonist
        node.control(control)

    def _sdo(self, node: Node, cob: int, data: bytes, timestamp: float) -> None:
        if len(data) != 8:
            self._count_malformed(node)
            return
        if node.nmt == "stopped":  # CiA 301: a stopped node serves no SDO
            self._count_unexpected()
            return
        node.sdo_request(cob, data, timestamp)

    def _sync(self, data: bytes) -> None:
        if len(data) > 1:
            self._count_malformed(None)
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
        for node, sub in self.binding.step(list(self.nodes.values()), period):
            self._emcy(node, "setpoint_clamped", bytes([sub]))

    def _transmit_tpdos(self, nodes: list[Node] | None = None) -> None:
        for node, tpdo1, tpdo2 in self.binding.read_back(
                nodes if nodes is not None else list(self.nodes.values())):
            self._send(od.TPDO1_BASE + node.node_id, tpdo1)
            self._send(od.TPDO2_BASE + node.node_id, tpdo2)

    def _orphaned(self, now: float) -> bool:
        """The master's heartbeat was lost and a node is in FAULT: nobody drives the
        plant's time by SYNC, and the safe state has to be reached (after a normal end,
        with every node DISABLED, the plant waits for the next master as it was)."""
        if self._master_seen is None:
            return False
        timeout = self.nodes[self._first_id].master[1]
        return bool(timeout) and now - self._master_seen > timeout and any(
            node.state == State.FAULT for node in self.nodes.values())

    def _refresh_actual_values(self) -> None:
        """The actual values (0x6381, 0x6004) as the plant is now, for SDO readers, without
        sending TPDOs (those answer SYNCs)."""
        for _ in self.binding.read_back(list(self.nodes.values()), operational_only=False):
            pass

    def _check_master(self, now: float) -> None:
        if self._master_seen is None:
            return  # not monitoring before the master's first heartbeat
        for node in self.nodes.values():
            timeout = node.master[1]
            if (timeout and node.state in (State.ACTIVE, State.HOLD)
                    and now - self._master_seen > timeout):
                self._fault(node, "heartbeat_lost", "the master's heartbeat stopped")
                node.status_flags |= StatusBit.HEARTBEAT_LOST

    def _fault(self, node: Node, reason: str, text: str) -> None:
        if node.state != State.FAULT:
            log.warning("node %d: %s -> FAULT", node.node_id, text)
            node.state = State.FAULT
            node.values[(0x1001, 0)] = 0x01
            self._emcy(node, reason)  # the safe state applies from the next plant step

    def _emcy(self, node: Node, reason: str, extra: bytes = b"") -> None:
        self._send(od.EMCY_BASE + node.node_id, od.emcy_payload(reason, extra))

    def _count_malformed(self, node: Node | None) -> None:
        """One malformed frame; each node it concerns (all, for SYNC and NMT) sends EMCY
        0x8210 at its first."""
        self.malformed += 1
        self._count_in_od(0x2003, self.malformed)
        for concerned in [node] if node is not None else self.nodes.values():
            if not concerned.malformed_reported:
                concerned.malformed_reported = True
                self._emcy(concerned, "pdo_length")

    def _count_unexpected(self) -> None:
        self.unexpected += 1
        self._count_in_od(0x2005, self.unexpected)

    def _count_in_od(self, index: int, count: int) -> None:
        for node in self.nodes.values():
            node.values[(index, 0)] = count

    def _send(self, cob: int, data: bytes) -> None:
        try:
            self.bus.send(can.Message(arbitration_id=cob, data=data, is_extended_id=False))
        except (can.CanError, OSError) as exc:
            log.warning("bus send of 0x%03X failed: %s", cob, exc)

    def state_of(self, node_id: int) -> str:
        return State.NAMES[self.nodes[node_id].state]

    def summary(self) -> dict[str, Any]:
        """For logs: the nodes' states and the counters of frames that were no use."""
        return {"states": {nid: self.state_of(nid) for nid in self.nodes},
                "syncs": self.syncs, "malformed": self.malformed,
                "unexpected": self.unexpected, "undecodable": self.garbage}
