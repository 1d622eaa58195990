"""Host side: ``can-valve`` (a PressureValve) and ``can-encoder`` (a Robot) over CANopen.

Both drivers share one connection per (interface, channel)
(:class:`~handeye_drivers.can.link.CanLink`) on a python-can bus chosen with python-can's
own arguments (``bus_options`` passed through), so ``socketcan`` on ``vcan0``,
``virtual``, ``udp_multicast`` or a vendor backend work unchanged. ``can-valve`` produces
SYNC: in lock-step mode one per control period (it is ``Steppable``: each step sends SYNC
and waits for every node's TPDOs), in real-time mode periodically.

Every run records the bus traffic (``can.log`` in the run directory; any format python-can
writes, by the ``trace`` file's suffix) and the bus load the protocol puts on a real bus at
the configured bitrate (``can-busload.json``). A run begins with an NMT reset of every node
(the units' power-on state, their plant's included) and ends in the protocol's order: the
nodes disabled, NMT pre-operational, then the connection closed, so a normal end trips no
watchdog and the next run starts as the first did.
"""

from __future__ import annotations

import json
import logging
import struct
from pathlib import Path
from typing import Any, Literal

import numpy as np

from handeye_drivers.can import objects as od
from handeye_drivers.can.bus import TRACE_SUFFIXES
from handeye_drivers.can.busload import bus_load
from handeye_drivers.can.link import CanLink
from handeye_drivers.can.objects import ControlBit
from handeye_hal.arrays import FloatArray
from handeye_hal.devices import PressureValve, Robot
from handeye_hal.driver import Driver
from handeye_hal.errors import ConfigError
from handeye_hal.plant import DeviceSet, Steppable
from handeye_hal.types import JointLimits, JointState, PressureState, ValveState, ValveStatus
from handeye_hal.units import Radians, Seconds

__all__ = ["CanEncoderDriver", "CanValveDriver"]

log = logging.getLogger(__name__)


class CanPressureValve(PressureValve):
    """The valve channels of all nodes: RPDO set-points out, TPDO pressures in; two per
    node (``<joint>.agonist``, ``.antagonist``) or one (named as given)."""

    def __init__(self, link: CanLink, supply: float, joints: tuple[str, ...],
                 per_node: int = 2) -> None:
        super().__init__("can-valve")
        self.link = link
        self.supply = supply
        self.per_node = per_node
        self._channels = tuple(f"{j}.{side}" for j in joints for side in ("agonist",
                                                                          "antagonist")) \
            if per_node == 2 else joints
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
        per = self.per_node
        for k, nid in enumerate(self.link.node_ids):
            counts = [od.pascal_to_counts(p, self.supply) for p in pressures[per * k:per * k + per]]
            counts += [0] * (2 - per)
            self.link.send(od.RPDO1_BASE + nid, struct.pack("<hhH", *counts, self._control))

    def _read_pressures(self) -> PressureState:
        per = self.per_node
        p = np.empty(per * len(self.link.node_ids))
        stamp = 0.0
        for k, nid in enumerate(self.link.node_ids):
            stamp, data = self.link.latest(od.TPDO1_BASE + nid)
            sides = struct.unpack("<hhH", data)[:per]
            p[per * k:per * k + per] = [od.counts_to_pascal(c, self.supply) for c in sides]
        return PressureState(t=stamp, p=p)

    def _status(self) -> ValveStatus:
        states, faults, clamped = [], [], []
        for nid in self.link.node_ids:
            word = self.link.status_word(nid)
            states.append(word & 0x3)
            if word & od.StatusBit.FAULT:
                faults.append(f"node {nid}: fault (status 0x{word:04X})")
            clamped += [bool(word & od.StatusBit.CLAMPED_AGONIST),
                        bool(word & od.StatusBit.CLAMPED_ANTAGONIST)][:self.per_node]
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


def _check_node_ids(node_ids: tuple[int, ...]) -> None:
    """CANopen node IDs: distinct whole numbers 1-126 (0 addresses every node in NMT, 127
    is the host's own, whose heartbeat the units watch)."""
    if not node_ids or len(set(node_ids)) != len(node_ids) or not all(
            isinstance(n, int) and not isinstance(n, bool) and 1 <= n < od.MASTER_NODE_ID
            for n in node_ids):
        raise ConfigError(f"expected distinct CANopen node IDs in 1..126 (127 is the host's), "
                          f"got {list(node_ids)}", path="node_ids")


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
        One node per joint (or per channel).
    joint_names : tuple of str
        Names for the channels (``<joint>.agonist``, or the channels' own names with one
        channel per node); default ``node<N>``.
    channels_per_node : 1 or 2
        Two for units that drive a joint's two tubes (the SoftArm), one for units that
        each drive one channel (the soft manipulator's chambers).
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
    bus_options : table
        More arguments for python-can's bus, passed through unchanged (e.g.
        ``{ receive_own_messages = false }``, a vendor backend's own options).
    trace : str
        File name of the traffic trace in the run directory; its suffix picks the format
        (``.log`` candump, ``.asc``, ``.blf``, ``.trc``, ``.csv``).
    """

    def __init__(self, *, interface: str = "virtual", channel: str = "handeye",
                 node_ids: tuple[int, ...] = (1,), joint_names: tuple[str, ...] = (),
                 channels_per_node: Literal[1, 2] = 2,
                 bitrate: int = 1_000_000, lockstep: bool = True, period: Seconds = 0.02,
                 watchdog_periods: int = 10, safe_state: Literal["hold", "vent"] = "hold",
                 heartbeat_time: Seconds = 0.1, master_timeout: Seconds = 0.5,
                 timeout: Seconds = 2.0, bus_options: dict[str, Any] | None = None,
                 trace: str = "can.log") -> None:
        _check_node_ids(node_ids)
        if period <= 0 or timeout <= 0 or heartbeat_time <= 0:
            raise ConfigError("period, timeout and heartbeat_time must be > 0 s")
        if Path(trace).name != trace or Path(trace).suffix.lower() not in TRACE_SUFFIXES:
            raise ConfigError(f"expected a file name ending in one of {', '.join(TRACE_SUFFIXES)}"
                              f", got {trace!r}", path="trace")
        self.trace = trace
        self.joints = _joints(node_ids, joint_names)
        self.lockstep = lockstep
        self.period = period
        self.link = CanLink.shared(interface=interface, channel=channel, node_ids=node_ids,
                                   bitrate=bitrate, timeout=timeout,
                                   bus_options=dict(bus_options or {}))
        try:
            supply = self.link.configure(
                watchdog_periods=watchdog_periods, safe_state=1 if safe_state == "vent" else 0,
                period=period, heartbeat_time=heartbeat_time, master_timeout=master_timeout)
            self.valves = CanPressureValve(self.link, supply, self.joints, channels_per_node)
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
        self.link.start_trace(directory / self.trace)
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
    bus_options : table
        As for ``can-valve`` (the same connection is shared).
    """

    def __init__(self, *, interface: str = "virtual", channel: str = "handeye",
                 node_ids: tuple[int, ...] = (1,), joint_names: tuple[str, ...] = (),
                 half_range: Radians = 0.8727, bitrate: int = 1_000_000,
                 timeout: Seconds = 2.0, bus_options: dict[str, Any] | None = None) -> None:
        _check_node_ids(node_ids)
        self.link = CanLink.shared(interface=interface, channel=channel, node_ids=node_ids,
                                   bitrate=bitrate, timeout=timeout,
                                   bus_options=dict(bus_options or {}))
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
