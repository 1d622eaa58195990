"""The host's CANopen connection to the servo-valve nodes, shared by both drivers.

One python ``canopen`` network per (interface, channel) on the host's bus (a
:class:`~handeye_drivers.can.bus.TolerantBus` around any python-can bus). At start-up every
node is reset by NMT (the power-on state), its device type (0x1000) read and a wrong profile
refused, and it is configured by SDO and started; in lock-step mode each step sends SYNC
and waits for every node's TPDOs. The last driver to let go ends in the protocol's order:
the nodes disabled, NMT pre-operational, the bus closed.
"""

from __future__ import annotations

import functools
import logging
import struct
import threading
import time
from pathlib import Path
from typing import Any

import can
import canopen

from handeye_drivers.can import objects as od
from handeye_drivers.can.bus import TolerantBus
from handeye_drivers.can.objects import ControlBit
from handeye_hal.errors import (
    ConfigError,
    DeviceInitializationError,
    DeviceOperationError,
    DeviceTimeoutError,
)

__all__ = ["CanLink"]

log = logging.getLogger(__name__)

_LINKS: dict[tuple[str, str], CanLink] = {}

_PDO_LENGTH = {od.TPDO1_BASE: 6, od.TPDO2_BASE: 4}
"""Bytes of each TPDO: pressures and status word (6), position value (4)."""
_NMT_NAMES = {0x00: "boot-up", 0x04: "stopped", 0x05: "operational", 0x7F: "pre-operational"}


class CanLink:
    """One CANopen connection to the servo-valve nodes (shared by both drivers)."""

    def __init__(self, *, interface: str, channel: str, node_ids: tuple[int, ...],
                 bitrate: int, timeout: float, bus_options: dict[str, Any]) -> None:
        self.key = (interface, channel)
        self.node_ids = node_ids
        self.bitrate = bitrate
        self.timeout = timeout
        self.users = 0
        try:
            inner = can.Bus(interface=interface, channel=channel, bitrate=bitrate,
                            **bus_options)
        except (can.CanError, OSError, ValueError, ImportError, TypeError) as exc:
            raise DeviceInitializationError(
                f"cannot open CAN bus interface={interface!r} channel={channel!r} with "
                f"bus_options {bus_options}: {exc}; check the interface name, the options "
                "and that the channel exists (e.g. scripts/setup-vcan.sh for vcan0)") from exc
        accept = {base + nid for nid in node_ids
                  for base in (od.TPDO1_BASE, od.TPDO2_BASE, od.HEARTBEAT_BASE, od.EMCY_BASE,
                               od.SDO_TX_BASE)}
        self.bus = TolerantBus(inner, accept)
        self.network = canopen.Network(self.bus).connect()
        self._condition = threading.Condition()
        self._received: dict[int, tuple[float, bytes]] = {}
        self._cycle = 0
        self._seen: dict[int, int] = {}
        self.emcy: list[tuple[int, int, float]] = []
        self.malformed: dict[int, int] = {}
        """Received PDOs of the wrong length, by identifier (counted, never stored)."""
        self.nmt_states: dict[int, int] = {}
        """The NMT state each node's newest heartbeat reports (0x05 operational...)."""
        self.nodes: dict[int, canopen.RemoteNode] = {}
        self._booted: set[int] = set()
        for nid in node_ids:
            node = canopen.RemoteNode(nid, od.load_od(nid))
            self.network.add_node(node)
            node.emcy.add_callback(functools.partial(self._on_emcy, nid))
            self.nodes[nid] = node
            for base in (od.TPDO1_BASE, od.TPDO2_BASE):
                self.network.subscribe(base + nid, self._on_pdo)
            self.network.subscribe(od.HEARTBEAT_BASE + nid, self._on_heartbeat)

    @classmethod
    def shared(cls, **kwargs: Any) -> CanLink:
        key = (kwargs["interface"], kwargs["channel"])
        link = _LINKS.get(key)
        if link is None:
            link = _LINKS[key] = cls(**kwargs)
        elif link.node_ids != kwargs["node_ids"]:
            raise ConfigError(f"the drivers on {key} name different node IDs: "
                              f"{link.node_ids} and {kwargs['node_ids']}")
        link.users += 1
        return link

    def release(self) -> None:
        """Close when the last driver lets go, in the protocol's order: every node disabled
        (pressures held), NMT pre-operational, SYNC and heartbeat stopped, then the bus."""
        self.users -= 1
        if self.users > 0:
            return
        _LINKS.pop(self.key, None)
        try:
            self.network.sync.stop()
            for nid in self.node_ids:
                held = self._received.get(od.TPDO1_BASE + nid, (0.0, bytes(6)))[1]
                agonist, antagonist, _ = struct.unpack("<hhH", held)
                self.send(od.RPDO1_BASE + nid, struct.pack("<hhH", agonist, antagonist, 0))
            self.network.nmt.send_command(0x80)  # pre-operational, all nodes
        except (can.CanError, OSError, DeviceOperationError) as exc:
            log.warning("the nodes could not be disabled in order: %s", exc)
        self.network.disconnect()

    # -- receiving ------------------------------------------------------------------------
    def _on_pdo(self, cob: int, data: bytearray, timestamp: float) -> None:
        expected = _PDO_LENGTH[cob & 0x780]
        if len(data) != expected:  # counted and dropped: the reader keeps the last good one
            with self._condition:
                self.malformed[cob] = self.malformed.get(cob, 0) + 1
            if self.malformed[cob] == 1:
                log.warning("a PDO 0x%03X of %d bytes (expected %d); such are counted and "
                            "dropped", cob, len(data), expected)
            return
        with self._condition:
            self._received[cob] = (timestamp, bytes(data))
            self._seen[cob] = self._cycle
            self._condition.notify_all()

    def _on_heartbeat(self, cob: int, data: bytearray, timestamp: float) -> None:
        if len(data) != 1:
            return
        nid, state = cob - od.HEARTBEAT_BASE, data[0] & 0x7F
        with self._condition:
            self.nmt_states[nid] = state
            if state == 0x00:  # a boot-up
                self._booted.add(nid)
            self._condition.notify_all()

    def reset_nodes(self) -> None:
        """NMT reset of every node and wait for all their boot-ups: the power-on state.

        A node found in FAULT (a host before died and let the watchdog trip) is named in a
        warning first: the reset clears it, but the operator should know.
        """
        for nid, node in self.nodes.items():
            try:
                status = int(node.sdo[0x6041].raw)
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError):
                continue  # no answer: the boot-up wait below says what is wrong
            if status & od.StatusBit.FAULT:
                log.warning("node %d was in FAULT at start (status 0x%04X, error register "
                            "0x%02X); the NMT reset clears it", nid, status,
                            int(node.sdo[0x1001].raw))
        with self._condition:
            self._booted.clear()
        self.network.nmt.send_command(0x81)
        deadline = time.monotonic() + self.timeout
        with self._condition:
            while not self._booted >= set(self.node_ids):
                left = deadline - time.monotonic()
                if left <= 0:
                    missing = sorted(set(self.node_ids) - self._booted)
                    raise DeviceTimeoutError(
                        f"nodes {missing} did not boot up within {self.timeout} s after an "
                        "NMT reset; is `handeye valve serve` running on this bus?")
                self._condition.wait(left)

    def _on_emcy(self, nid: int, entry: Any) -> None:
        log.warning("EMCY from node %d: code 0x%04X register 0x%02X", nid, entry.code,
                    entry.register)
        self.emcy.append((nid, entry.code, time.time()))

    def latest(self, cob: int) -> tuple[float, bytes]:
        with self._condition:
            if cob not in self._received:
                raise DeviceTimeoutError(f"no PDO 0x{cob:03X} received yet; is the node "
                                         "operational and SYNC running?")
            return self._received[cob]

    def sync_and_wait(self) -> None:
        """Lock-step: one SYNC, then wait until every node answered with both TPDOs."""
        with self._condition:
            self._cycle += 1
            cycle = self._cycle
        self.heartbeat()
        self.network.sync.transmit()
        self.wait_for_answers(cycle)

    def wait_for_answers(self, cycle: int) -> None:
        """Wait until every node's two TPDOs arrived in ``cycle`` (0: the start-up answer)."""
        wanted = [base + nid for nid in self.node_ids for base in (od.TPDO1_BASE,
                                                                   od.TPDO2_BASE)]
        deadline = time.monotonic() + self.timeout
        with self._condition:
            while any(self._seen.get(cob, -1) < cycle for cob in wanted):
                self._raise_if_stopped(cycle)
                left = deadline - time.monotonic()
                if left <= 0:
                    missing = [c for c in wanted if self._seen.get(c, -1) < cycle]
                    raise DeviceTimeoutError(
                        f"no answer to SYNC {cycle} within {self.timeout} s from PDOs "
                        f"{', '.join(f'0x{c:03X}' for c in missing)}"
                        f"{self._why_silent(missing)}")
                self._condition.wait(left)

    def _raise_if_stopped(self, cycle: int) -> None:
        """A node that an NMT stop took out of operation answers no SYNC: say so now."""
        stopped = sorted(n for n in self.node_ids if self.nmt_states.get(n) == 0x04)
        if stopped and cycle > 0:
            raise DeviceOperationError(
                f"nodes {stopped} report NMT state stopped (heartbeat 0x04): something on "
                "the bus sent them an NMT stop, so they answer no SYNC; start them again "
                "(NMT start) or restart the run")

    def _why_silent(self, missing: list[int]) -> str:
        """What the host knows about the PDOs that did not come."""
        bad = [f"{self.malformed[c]} of 0x{c:03X}" for c in missing if c in self.malformed]
        if bad:
            return (f"; PDOs of the wrong length were dropped ({', '.join(bad)}): a node or "
                    "another sender on the bus sends frames of another layout")
        states = {n: self.nmt_states[n] for n in self.node_ids
                  if self.nmt_states.get(n, 0x05) != 0x05}
        if states:
            named = ", ".join(f"node {n}: {_NMT_NAMES.get(s, hex(s))} (0x{s:02X})"
                              for n, s in states.items())
            return f"; the nodes' heartbeats say {named}"
        return "; is `handeye valve serve` running on this bus?"

    def heartbeat(self) -> None:
        self.send(od.HEARTBEAT_BASE + od.MASTER_NODE_ID, b"\x05")

    def send(self, cob: int, data: bytes) -> None:
        try:
            self.network.send_message(cob, data)
        except (can.CanError, OSError) as exc:
            raise DeviceOperationError(f"CAN send of 0x{cob:03X} failed: {exc}") from exc

    # -- configuration ----------------------------------------------------------------------
    def configure(self, *, watchdog_periods: int, safe_state: int, period: float,
                  heartbeat_time: float, master_timeout: float) -> float:
        """Reset, check and configure every node; return the supply pressure [Pa]."""
        supply = 0.0
        self.reset_nodes()
        for nid, node in self.nodes.items():
            try:
                device_type = node.sdo[0x1000].raw
                if device_type & 0xFFFF != od.PROFILE:
                    raise DeviceInitializationError(
                        f"node {nid} reports device type 0x{device_type:08X}, expected profile "
                        f"{od.PROFILE} (CiA 408) in the low word; check the node IDs")
                node.sdo[0x2000].raw = watchdog_periods
                node.sdo[0x2001].raw = safe_state
                node.sdo[0x2004].raw = round(period * 1e6)
                node.sdo[0x1017].raw = round(heartbeat_time * 1e3)
                node.sdo[0x1016][1].raw = (od.MASTER_NODE_ID << 16) | round(master_timeout * 1e3)
                self.heartbeat()  # the consumer monitors from the master's first heartbeat
                supply = float(node.sdo[0x2002].raw)
                self._clear_fault(nid, node)
                node.sdo[0x6040].raw = ControlBit.ENABLE
            except canopen.SdoCommunicationError as exc:
                raise DeviceTimeoutError(f"node {nid} does not answer SDO requests: {exc}; "
                                         "is `handeye valve serve` running?") from exc
            except canopen.SdoAbortedError as exc:
                raise DeviceInitializationError(f"node {nid} refused its configuration: "
                                                f"{exc}") from exc
        # One broadcast start: every node answers with its TPDOs once, so the state is known
        # before the first SYNC (and a plant's noise is sampled as in an in-process run).
        self.network.nmt.send_command(0x01)
        self.wait_for_answers(cycle=0)
        return supply

    @staticmethod
    def _clear_fault(nid: int, node: Any) -> None:
        """A unit still in FAULT from an earlier session (say, a host that died and let its
        heartbeat stop) would ignore the enable and leave the run with dead valves: reset it,
        say so, and refuse to go on if it stays in FAULT."""
        status = int(node.sdo[0x6041].raw)
        if not status & od.StatusBit.FAULT:
            return
        log.warning("node %d was in FAULT at start (status 0x%04X, error register 0x%02X); "
                    "resetting it", nid, status, int(node.sdo[0x1001].raw))
        for control in (0, ControlBit.FAULT_RESET, 0):  # a rising edge of the reset bit
            node.sdo[0x6040].raw = control
        status = int(node.sdo[0x6041].raw)
        if status & od.StatusBit.FAULT:
            raise DeviceInitializationError(
                f"node {nid} stays in FAULT after a fault reset (status 0x{status:04X}); "
                "see the unit's log (the output of `handeye valve serve`) and restart it")

    def status_word(self, nid: int) -> int:
        return struct.unpack("<hhH", self.latest(od.TPDO1_BASE + nid)[1])[2]

    # -- trace ---------------------------------------------------------------------------
    def start_trace(self, path: Path) -> None:
        self.bus.start_trace(path)
