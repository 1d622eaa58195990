"""One servo-valve node: its object values, its SDO server and its device state machine.

The SDO protocol (expedited and segmented, upload and download, CiA 301 abort codes) is
canopen's own server (``canopen.LocalNode``), serving the object dictionary of
:mod:`~handeye_drivers.can.objects`; the values live here, so the unit reads them at no
cost each SYNC. Writes are checked against the entry's access and range before anything
changes (aborts 0x06010002, 0x06090030-32); a write of the control word drives the
CiA 408-style state machine DISABLED/HOLD/ACTIVE/FAULT.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import canopen
from canopen.sdo.exceptions import SdoAbortedError

from handeye_drivers.can import objects as od
from handeye_drivers.can.objects import ControlBit, State

__all__ = ["Node"]

ABORT_READ_ONLY = 0x06010002
ABORT_RANGE_HIGH = 0x06090031
ABORT_RANGE_LOW = 0x06090032
_ENTRIES = {(e.index, e.subindex): e for e in od.OBJECTS}


class Node:
    """The state of one node (one joint) and its SDO server.

    Parameters
    ----------
    node_id : int
    joint : int
        Index of the node's joint in the plant.
    network : canopen.Network
        The network the SDO server answers on (frames are handed to :meth:`sdo_request`).
    on_control : callable
        Called with the node after every write of the control word.
    malformed_seen : callable
        Whether the unit has counted a malformed frame (a status bit).
    """

    def __init__(self, node_id: int, joint: int, network: canopen.Network,
                 on_control: Callable[[Node], None],
                 malformed_seen: Callable[[], bool]) -> None:
        self.node_id, self.joint = node_id, joint
        self._on_control = on_control
        self._malformed_seen = malformed_seen
        self.values: dict[tuple[int, int], int] = {}
        self.local = canopen.LocalNode(node_id, od.build_od(node_id))
        network.add_node(self.local)
        # the unit produces heartbeats and handles NMT itself: drop canopen's NMT slave
        self.local._write_callbacks.remove(self.local.nmt.on_write)
        network.unsubscribe(0, self.local.nmt.on_command)
        self.local.add_read_callback(self._read)
        self.local.add_write_callback(self._write)
        self.reset()

    def reset(self) -> None:
        """The power-on state: default values, DISABLED, pre-operational."""
        self.values = {key: entry.value_for(self.node_id) for key, entry in _ENTRIES.items()}
        self.nmt = "pre-operational"
        self.state = State.DISABLED
        self.status_flags = 0
        self.syncs_without_setpoint = 0
        self.last_control = 0
        self.malformed_reported = False

    # -- SDO ------------------------------------------------------------------------------
    def sdo_request(self, cob: int, data: bytes, timestamp: float) -> None:
        """One SDO request frame (8 bytes) for canopen's server."""
        self.local.sdo.on_request(cob, data, timestamp)

    def _read(self, index: int, subindex: int, od: Any) -> int | None:
        if (index, subindex) == (0x6041, 0):
            return self.status()
        return self.values.get((index, subindex))

    def _write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        entry = _ENTRIES.get((index, subindex))
        if entry is None or entry.access != "rw":
            raise SdoAbortedError(ABORT_READ_ONLY)
        value = int.from_bytes(data, "little", signed=entry.signed)
        if entry.low is not None and value < entry.low:
            raise SdoAbortedError(ABORT_RANGE_LOW)
        if entry.high is not None and value > entry.high:
            raise SdoAbortedError(ABORT_RANGE_HIGH)
        self.values[(index, subindex)] = value
        if (index, subindex) == (0x6040, 0):
            self.control(value)

    # -- the device state machine ---------------------------------------------------------
    def control(self, word: int) -> bool:
        """A control word (RPDO or SDO); True when it reset a fault."""
        rising = word & ~self.last_control
        self.last_control = word
        self.values[(0x6040, 0)] = word
        if self.state == State.FAULT:
            if rising & ControlBit.FAULT_RESET:
                self.state, self.status_flags, self.syncs_without_setpoint = State.DISABLED, 0, 0
                self._on_control(self)
                return True
            return False
        if word & ControlBit.HOLD:
            self.state = State.HOLD
        elif word & ControlBit.ENABLE:
            self.state = State.ACTIVE
        else:
            self.state = State.DISABLED
        self._on_control(self)
        return False

    @property
    def master(self) -> tuple[int, float]:
        """The heartbeat consumer's (master node ID, timeout [s]) from 0x1016:1."""
        consumer = self.values[(0x1016, 1)]
        return (consumer >> 16) & 0x7F, (consumer & 0xFFFF) / 1e3

    def status(self) -> int:
        """The status word 0x6041 now."""
        status = self.state | self.status_flags
        if self.state == State.FAULT:
            status |= od.StatusBit.FAULT
        if self._malformed_seen():
            status |= od.StatusBit.MALFORMED_SEEN
        self.values[(0x6041, 0)] = status
        return status
