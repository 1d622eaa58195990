"""Host side: ``can-valve`` (a PressureValve) and ``can-encoder`` (a Robot) over CANopen.

Both drivers share one connection per (interface, channel): a python ``canopen`` network
on a python-can bus chosen with python-can's own arguments, so ``socketcan`` on ``vcan0``,
``virtual``, ``udp_multicast`` or a vendor backend work unchanged. At start-up each node's
device type (0x1000) is read and a wrong profile refused; the nodes are configured by SDO
and started by NMT. ``can-valve`` produces SYNC: in lock-step mode one per control period
(it is ``Steppable``: each step sends SYNC and waits for every node's TPDOs), in real-time
mode periodically.

Every run records the bus traffic in candump format (``can.log`` in the run directory) and
the bus load the protocol puts on a real bus at the configured bitrate (``can-busload.json``).
"""

from __future__ import annotations

import functools
import json
import logging
import struct
import threading
import time
from pathlib import Path
from typing import Any, Literal

import can
import canopen
import numpy as np

from handeye_drivers.can import objects as od
from handeye_drivers.can.busload import bus_load
from handeye_drivers.can.objects import ControlBit
from handeye_hal.arrays import FloatArray
from handeye_hal.devices import PressureValve, Robot
from handeye_hal.driver import Driver
from handeye_hal.errors import (
    ConfigError,
    DeviceInitializationError,
    DeviceOperationError,
    DeviceTimeoutError,
)
from handeye_hal.plant import DeviceSet, Steppable
from handeye_hal.types import JointLimits, JointState, PressureState, ValveState, ValveStatus
from handeye_hal.units import Radians, Seconds

__all__ = ["CanEncoderDriver", "CanLink", "CanValveDriver"]

log = logging.getLogger(__name__)

_LINKS: dict[tuple[str, str], CanLink] = {}


class CanLink:
    """One CANopen connection to the servo-valve nodes (shared by both drivers)."""

    def __init__(self, *, interface: str, channel: str, node_ids: tuple[int, ...],
                 bitrate: int, timeout: float, bus_options: dict[str, Any]) -> None:
        self.key = (interface, channel)
        self.node_ids = node_ids
        self.bitrate = bitrate
        self.timeout = timeout
        self.users = 0
        self.network = canopen.Network()
        try:
            self.network.connect(interface=interface, channel=channel, bitrate=bitrate,
                                 **bus_options)
        except (can.CanError, OSError, ValueError, ImportError) as exc:
            raise DeviceInitializationError(
                f"cannot open CAN bus interface={interface!r} channel={channel!r}: {exc}; "
                "check the interface name and that the channel exists (e.g. "
                "scripts/setup-vcan.sh for vcan0)") from exc
        self._bus_args = {"interface": interface, "channel": channel, **bus_options}
        self._condition = threading.Condition()
        self._received: dict[int, tuple[float, bytes]] = {}
        self._cycle = 0
        self._seen: dict[int, int] = {}
        self.emcy: list[tuple[int, int, float]] = []
        self.nodes: dict[int, canopen.RemoteNode] = {}
        self._trace: tuple[can.BusABC, can.Notifier, can.Listener] | None = None
        for nid in node_ids:
            node = canopen.RemoteNode(nid, od.load_od(nid))
            self.network.add_node(node)
            node.emcy.add_callback(functools.partial(self._on_emcy, nid))
            self.nodes[nid] = node
            for base in (od.TPDO1_BASE, od.TPDO2_BASE):
                self.network.subscribe(base + nid, self._on_pdo)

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
        self.users -= 1
        if self.users > 0:
            return
        _LINKS.pop(self.key, None)
        self.stop_trace()
        try:
            self.network.sync.stop()
            for node in self.nodes.values():
                node.nmt.send_command(0x02)  # stop
        except (can.CanError, OSError):
            pass
        self.network.disconnect()

    # -- receiving ------------------------------------------------------------------------
    def _on_pdo(self, cob: int, data: bytearray, timestamp: float) -> None:
        with self._condition:
            self._received[cob] = (timestamp, bytes(data))
            self._seen[cob] = self._cycle
            self._condition.notify_all()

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
                left = deadline - time.monotonic()
                if left <= 0:
                    missing = [f"0x{c:03X}" for c in wanted if self._seen.get(c, -1) < cycle]
                    raise DeviceTimeoutError(
                        f"no answer to SYNC {cycle} within {self.timeout} s from PDOs "
                        f"{', '.join(missing)}; is `handeye valve serve` running on this bus?")
                self._condition.wait(left)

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
        """Check and configure every node; return the supply pressure [Pa]."""
        supply = 0.0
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
        if self._trace is not None:
            return
        tap = can.Bus(**self._bus_args)
        writer = can.Logger(str(path))
        self._trace = (tap, can.Notifier(tap, [writer]), writer)

    def stop_trace(self) -> None:
        if self._trace is not None:
            tap, notifier, writer = self._trace
            notifier.stop()
            writer.stop()
            tap.shutdown()
            self._trace = None


def _bus_options(receive_own_messages: bool) -> dict[str, Any]:
    return {"receive_own_messages": receive_own_messages} if receive_own_messages else {}


class CanPressureValve(PressureValve):
    """The valve channels of all nodes: RPDO set-points out, TPDO pressures in."""

    def __init__(self, link: CanLink, supply: float, joints: tuple[str, ...]) -> None:
        super().__init__("can-valve")
        self.link = link
        self.supply = supply
        self._channels = tuple(f"{j}.{side}" for j in joints for side in ("agonist",
                                                                          "antagonist"))
        self._control = ControlBit.ENABLE

    @property
    def channel_names(self) -> tuple[str, ...]:
        return self._channels

    @property
    def pressure_range(self) -> tuple[float, float]:
        return (0.0, self.supply)

    @property
    def resolution_bits(self) -> int:
        return 11

    def _write_pressures(self, pressures: FloatArray) -> None:
        for k, nid in enumerate(self.link.node_ids):
            counts = [od.pascal_to_counts(p, self.supply) for p in pressures[2 * k:2 * k + 2]]
            self.link.send(od.RPDO1_BASE + nid, struct.pack("<hhH", *counts, self._control))

    def _read_pressures(self) -> PressureState:
        p = np.empty(2 * len(self.link.node_ids))
        stamp = 0.0
        for k, nid in enumerate(self.link.node_ids):
            stamp, data = self.link.latest(od.TPDO1_BASE + nid)
            agonist, antagonist, _ = struct.unpack("<hhH", data)
            p[2 * k] = od.counts_to_pascal(agonist, self.supply)
            p[2 * k + 1] = od.counts_to_pascal(antagonist, self.supply)
        return PressureState(t=stamp, p=p)

    def _status(self) -> ValveStatus:
        states, faults, clamped = [], [], []
        for nid in self.link.node_ids:
            word = self.link.status_word(nid)
            states.append(word & 0x3)
            if word & od.StatusBit.FAULT:
                faults.append(f"node {nid}: fault (status 0x{word:04X})")
            clamped += [bool(word & od.StatusBit.CLAMPED_AGONIST),
                        bool(word & od.StatusBit.CLAMPED_ANTAGONIST)]
        worst = max(states)
        state = {0: ValveState.DISABLED, 1: ValveState.HOLD, 2: ValveState.ACTIVE,
                 3: ValveState.FAULT}[worst]
        return ValveStatus(state=state, faults=tuple(faults), clamped=tuple(clamped))

    def reset_faults(self) -> None:
        """Rising fault-reset edge, then enable again (CiA 408 style)."""
        self._control = ControlBit.FAULT_RESET
        for nid in self.link.node_ids:
            self.link.send(od.RPDO1_BASE + nid, struct.pack("<hhH", 0, 0, self._control))
        self._control = ControlBit.ENABLE


class CanEncoders(Robot):
    """Joint angles from each node's position value (TPDO2); no velocities, no commands."""

    def __init__(self, link: CanLink, joints: tuple[str, ...], half_range: float) -> None:
        super().__init__("can-encoder")
        self.link = link
        self._joints = joints
        n = len(joints)
        self._limits = JointLimits(np.full(n, -half_range), np.full(n, half_range),
                                   np.full(n, np.inf))

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._joints

    @property
    def joint_limits(self) -> JointLimits:
        return self._limits

    def _read_state(self) -> JointState:
        q = np.empty(len(self._joints))
        stamp = 0.0
        for k, nid in enumerate(self.link.node_ids):
            stamp, data = self.link.latest(od.TPDO2_BASE + nid)
            q[k] = od.counts_to_radians(struct.unpack("<i", data)[0])
        return JointState(t=stamp, q=q, dq=np.full(q.size, np.nan))


def _joints(node_ids: tuple[int, ...], joint_names: tuple[str, ...]) -> tuple[str, ...]:
    if joint_names and len(joint_names) != len(node_ids):
        raise ConfigError(f"expected one joint name per node ({len(node_ids)}), got "
                          f"{len(joint_names)}", path="joint_names")
    return joint_names or tuple(f"node{nid}" for nid in node_ids)


class CanValveDriver(Driver, Steppable):
    """``can-valve``: the servo-valve units' pressures as a PressureValve, and SYNC.

    Parameters
    ----------
    interface, channel : str
        python-can bus arguments (e.g. ``virtual``/``vcan0``, ``socketcan``/``vcan0``,
        ``udp_multicast``/``239.74.163.2``).
    node_ids : tuple of int
        One node per joint.
    joint_names : tuple of str
        Names for the channels (``<joint>.agonist``); default ``node<N>``.
    bitrate : int
        Bus bitrate [bit/s] (for real buses and the bus-load figure).
    lockstep : bool
        One SYNC per control period, waiting for the answers (deterministic).
    period : float
        Control period [s] (lock-step period of the units, or the SYNC period).
    watchdog_periods : int
        SYNC periods without a set-point before a unit faults.
    safe_state : "hold" or "vent"
    heartbeat_time : float
        Heartbeat period of the units [s].
    master_timeout : float
        The units fault when the host's heartbeat is silent this long [s] (0: off).
    timeout : float
        Longest wait for an SDO or a SYNC's answers [s].
    receive_own_messages : bool
        Passed to python-can (some transports need it off, the default).
    """

    def __init__(self, *, interface: str = "virtual", channel: str = "handeye",
                 node_ids: tuple[int, ...] = (1,), joint_names: tuple[str, ...] = (),
                 bitrate: int = 1_000_000, lockstep: bool = True, period: Seconds = 0.02,
                 watchdog_periods: int = 10, safe_state: Literal["hold", "vent"] = "hold",
                 heartbeat_time: Seconds = 0.1, master_timeout: Seconds = 0.5,
                 timeout: Seconds = 2.0, receive_own_messages: bool = False) -> None:
        if not node_ids or len(set(node_ids)) != len(node_ids):
            raise ConfigError(f"expected distinct node IDs, got {list(node_ids)}",
                              path="node_ids")
        if period <= 0 or timeout <= 0 or heartbeat_time <= 0:
            raise ConfigError("period, timeout and heartbeat_time must be > 0 s")
        self.joints = _joints(node_ids, joint_names)
        self.lockstep = lockstep
        self.period = period
        self.link = CanLink.shared(interface=interface, channel=channel, node_ids=node_ids,
                                   bitrate=bitrate, timeout=timeout,
                                   bus_options=_bus_options(receive_own_messages))
        try:
            supply = self.link.configure(
                watchdog_periods=watchdog_periods, safe_state=1 if safe_state == "vent" else 0,
                period=period, heartbeat_time=heartbeat_time, master_timeout=master_timeout)
            self.valves = CanPressureValve(self.link, supply, self.joints)
            if not lockstep:
                self.link.network.sync.start(period)
                self._heartbeat = self.link.network.send_periodic(
                    od.HEARTBEAT_BASE + od.MASTER_NODE_ID, b"\x05", heartbeat_time / 2)
        except BaseException:
            self.link.release()
            raise
        self.load = bus_load(len(node_ids), period, heartbeat_time, bitrate)
        if self.load["load"] > 0.7:
            log.warning("the protocol loads a %d bit/s bus to %.0f %% (above 70 %%)", bitrate,
                        100 * self.load["load"])

    @property
    def devices(self) -> DeviceSet:
        return DeviceSet(valves=self.valves)

    def step(self, dt: float) -> None:
        if self.lockstep:
            self.link.sync_and_wait()

    def attach_run_directory(self, directory: Path) -> None:
        self.link.start_trace(directory / "can.log")
        (directory / "can-busload.json").write_text(json.dumps(self.load, indent=2) + "\n")

    def close(self) -> None:
        if getattr(self, "_closed", False):
            return
        self._closed = True
        self.valves.close()
        if not self.lockstep:
            self._heartbeat.stop()
        self.link.release()


class CanEncoderDriver(Driver):
    """``can-encoder``: the units' CiA 406 position values as a read-only Robot.

    Shares the connection of a ``can-valve`` driver on the same interface and channel
    (give the same ``interface``, ``channel`` and ``node_ids``).

    Parameters
    ----------
    interface, channel : str
    node_ids : tuple of int
    joint_names : tuple of str
    half_range : float
        Joint range reported to controllers, ± [rad].
    bitrate : int
    timeout : float
        [s]
    receive_own_messages : bool
    """

    def __init__(self, *, interface: str = "virtual", channel: str = "handeye",
                 node_ids: tuple[int, ...] = (1,), joint_names: tuple[str, ...] = (),
                 half_range: Radians = 0.8727, bitrate: int = 1_000_000,
                 timeout: Seconds = 2.0,
                 receive_own_messages: bool = False) -> None:
        self.link = CanLink.shared(interface=interface, channel=channel, node_ids=node_ids,
                                   bitrate=bitrate, timeout=timeout,
                                   bus_options=_bus_options(receive_own_messages))
        self.robot = CanEncoders(self.link, _joints(node_ids, joint_names), half_range)

    @property
    def devices(self) -> DeviceSet:
        return DeviceSet(robot=self.robot)

    def close(self) -> None:
        if getattr(self, "_closed", False):
            return
        self._closed = True
        self.robot.close()
        self.link.release()
