"""The servo-valve unit's object dictionary, COB-IDs and codes (CiA 301 / CiA 408 / CiA 406 style).

One CANopen node per joint. The two tubes of the joint are the two sub-indices of the
pressure-control objects: sub-index 1 the agonist, 2 the antagonist. Pressures travel as
11-bit set-point counts over [0, supply] (the SoftArm's servo-drive resolution, thesis
6.1.2); angles as encoder counts of ``ENCODER_COUNTS`` per revolution.

The object table below is the single source: it is built into canopen's own objects
(``ODVariable``, ``ODRecord`` for the PDO and identity objects, whose entries have mixed
types, ``ODArray`` for the homogeneous ones); the EDS (``handeye valve eds``) is written
from them by canopen's ``export_od``, the device serves them through canopen's SDO server,
and the host reads the EDS back with ``canopen.import_od``.
"""

from __future__ import annotations

import io
import math
import struct
from dataclasses import dataclass
from typing import Any, ClassVar

__all__ = [
    "COUNTS", "DEVICE_TYPE", "EMCY_CODES", "ENCODER_COUNTS", "GROUPS", "MASTER_NODE_ID",
    "OBJECTS", "ControlBit", "ObjectEntry", "ObjectGroup", "State", "StatusBit", "build_od",
    "eds_text", "emcy_payload", "load_od",
]

PROFILE = 408
DEVICE_TYPE = PROFILE  # 0x1000: profile 408 in the low word, no additional information
COUNTS = 2047  # 11-bit set-point full scale
ENCODER_COUNTS = 2**14  # per revolution (CiA 406 position value)
MASTER_NODE_ID = 0x7F  # the host's heartbeat comes from 0x700 + 0x7F
VENDOR_ID = 0  # no CiA vendor ID: a virtual device
PRODUCT, REVISION = 0x0408_0001, 0x0001_0000

VISIBLE_STRING = 9
DEVICE_NAME = "handeye-hal virtual servo-valve unit (CiA 408)"
"""0x1008: long enough that a master reads it by a segmented SDO upload."""
HARDWARE_VERSION = "virtual (no hardware)"


def software_version() -> str:
    """0x100A: the handeye-drivers release serving the node."""
    import importlib.metadata

    try:
        return f"handeye-drivers {importlib.metadata.version('handeye-drivers')}"
    except importlib.metadata.PackageNotFoundError:
        return "handeye-drivers (not installed)"


# Function codes (CiA 301 predefined connection set)
NMT, SYNC, EMCY_BASE, TPDO1_BASE, RPDO1_BASE, TPDO2_BASE = 0x000, 0x080, 0x080, 0x180, 0x200, 0x280
SDO_TX_BASE, SDO_RX_BASE, HEARTBEAT_BASE = 0x580, 0x600, 0x700


class State:
    """Device states (bits 0-1 of the status word)."""

    DISABLED, HOLD, ACTIVE, FAULT = 0, 1, 2, 3
    NAMES: ClassVar[dict[int, str]] = {0: "disabled", 1: "hold", 2: "active", 3: "fault"}


class ControlBit:
    """Device control word 0x6040."""

    ENABLE = 0x0001  # DISABLED/HOLD -> ACTIVE
    HOLD = 0x0002  # ACTIVE -> HOLD (keep the last pressures)
    FAULT_RESET = 0x0080  # FAULT -> DISABLED, on the rising edge


class StatusBit:
    """Status word 0x6041 (bits 0-1: the state)."""

    FAULT = 0x0008
    CLAMPED_AGONIST = 0x0010
    CLAMPED_ANTAGONIST = 0x0020
    WATCHDOG = 0x0040
    HEARTBEAT_LOST = 0x0080
    MALFORMED_SEEN = 0x0100


EMCY_CODES = {
    "setpoint_clamped": 0x6320,  # parameter error: set-point outside [0, 2047], clamped
    "rpdo_timeout": 0x8250,  # no set-point for the watchdog time
    "heartbeat_lost": 0x8130,  # the master's heartbeat stopped
    "pdo_length": 0x8210,  # a frame of the wrong length (PDO, SYNC, NMT)
    "reset": 0x0000,  # error reset / no error
}


def emcy_payload(reason: str, extra: bytes = b"") -> bytes:
    """The 8 bytes of an EMCY frame: the code of ``reason`` (:data:`EMCY_CODES`), the error
    register (generic error, 0 for a reset) and up to 5 manufacturer bytes."""
    register = 0 if reason == "reset" else 0x01
    return struct.pack("<HB", EMCY_CODES[reason], register) + extra.ljust(5, b"\x00")[:5]


@dataclass(frozen=True)
class ObjectEntry:
    """One object (index, sub-index) of the dictionary."""

    index: int
    subindex: int
    name: str
    data_type: int  # CiA 301 data type: 2 INTEGER8, 3 INTEGER16, 4 INTEGER32, 5-7 UNSIGNED8-32,
    # 9 VISIBLE_STRING
    access: str  # "ro", "rw", "const"
    default: int | str  # an int, "$NODEID+0x..." for node-relative COB-IDs, or the text of
    # a VISIBLE_STRING
    pdo_mappable: bool = False
    low: int | None = None
    high: int | None = None

    @property
    def size(self) -> int:
        if self.data_type == VISIBLE_STRING:
            return len(str(self.default).encode("ascii"))
        return {2: 1, 3: 2, 4: 4, 5: 1, 6: 2, 7: 4}[self.data_type]

    @property
    def signed(self) -> bool:
        return self.data_type in (2, 3, 4)

    def value_for(self, node_id: int) -> Any:
        """The default of this entry on node ``node_id``."""
        if self.data_type == VISIBLE_STRING:
            return self.default
        if isinstance(self.default, str):  # "$NODEID+0x..."
            return node_id + int(self.default.split("+")[1], 16)
        return self.default


@dataclass(frozen=True)
class ObjectGroup:
    """An object with sub-indices: a RECORD (entries of mixed types) or an ARRAY."""

    index: int
    name: str
    kind: str  # "record" or "array"
    entries: tuple[ObjectEntry, ...]


def _group(kind: str, index: int, name: str, access0: str,
           entries: list[tuple[str, int, str, int | str, bool]]) -> ObjectGroup:
    subs = [ObjectEntry(index, 0, "Highest sub-index supported", 5, access0, len(entries))]
    for sub, (sub_name, dtype, access, default, mappable) in enumerate(entries, start=1):
        subs.append(ObjectEntry(index, sub, sub_name, dtype, access, default, mappable))
    return ObjectGroup(index, name, kind, tuple(subs))


def _pdo(kind: str, index: int, what: str, cob: str) -> ObjectGroup:
    return _group("record", index, f"{kind} communication parameter ({what})", "const",
                  [("COB-ID used by PDO", 7, "rw", cob, False),
                   ("Transmission type", 5, "rw", 1, False)])


def _mapping(index: int, what: str, mapped: list[tuple[str, int]]) -> ObjectGroup:
    return _group("record", index, f"{what} mapping parameter", "rw",
                  [(name, 7, "rw", value, False) for name, value in mapped])


SCALARS: list[ObjectEntry] = [
    ObjectEntry(0x1000, 0, "Device type", 7, "ro", DEVICE_TYPE),
    ObjectEntry(0x1001, 0, "Error register", 5, "ro", 0),
    ObjectEntry(0x1008, 0, "Manufacturer device name", VISIBLE_STRING, "const", DEVICE_NAME),
    ObjectEntry(0x1009, 0, "Manufacturer hardware version", VISIBLE_STRING, "const",
                HARDWARE_VERSION),
    ObjectEntry(0x100A, 0, "Manufacturer software version", VISIBLE_STRING, "const",
                software_version()),
    ObjectEntry(0x1017, 0, "Producer heartbeat time", 6, "rw", 100),
    ObjectEntry(0x2000, 0, "Watchdog SYNC periods", 6, "rw", 10, low=1, high=10000),
    ObjectEntry(0x2001, 0, "Safe state", 5, "rw", 0, low=0, high=1),  # 0 hold, 1 vent
    ObjectEntry(0x2002, 0, "Supply pressure", 7, "ro", 600000),  # Pa
    ObjectEntry(0x2003, 0, "Malformed frame count", 7, "ro", 0),
    ObjectEntry(0x2004, 0, "Lock-step period", 7, "rw", 20000, low=100, high=10_000_000),  # us
    ObjectEntry(0x2005, 0, "Unexpected frame count", 7, "ro", 0),
    ObjectEntry(0x2006, 0, "Undecodable datagram count", 7, "ro", 0),
    ObjectEntry(0x6004, 0, "Position value", 4, "ro", 0, pdo_mappable=True),
    ObjectEntry(0x6040, 0, "Device control word", 6, "rw", 0, pdo_mappable=True),
    ObjectEntry(0x6041, 0, "Status word", 6, "ro", 0, pdo_mappable=True),
    ObjectEntry(0x6042, 0, "Device mode", 2, "rw", 1, low=1, high=1),  # 1: set-point via bus
]
GROUPS: list[ObjectGroup] = [
    _group("array", 0x1016, "Consumer heartbeat time", "const",
           [("Consumer heartbeat time 1", 7, "rw", 0, False)]),
    _group("record", 0x1018, "Identity object", "const",
           [("Vendor-ID", 7, "ro", VENDOR_ID, False), ("Product code", 7, "ro", PRODUCT, False),
            ("Revision number", 7, "ro", REVISION, False),
            ("Serial number", 7, "ro", 0, False)]),
    _pdo("RPDO", 0x1400, "RPDO1", "$NODEID+0x200"),
    _mapping(0x1600, "RPDO1", [("Set-point agonist", 0x63800110),
                               ("Set-point antagonist", 0x63800210),
                               ("Control word", 0x60400010)]),
    _pdo("TPDO", 0x1800, "TPDO1", "$NODEID+0x180"),
    _pdo("TPDO", 0x1801, "TPDO2", "$NODEID+0x280"),
    _mapping(0x1A00, "TPDO1", [("Actual agonist", 0x63810110),
                               ("Actual antagonist", 0x63810210),
                               ("Status word", 0x60410010)]),
    _mapping(0x1A01, "TPDO2", [("Position value", 0x60040020)]),
    _group("array", 0x6380, "Pressure set-point", "const",
           [("Set-point agonist", 3, "rw", 0, True), ("Set-point antagonist", 3, "rw", 0, True)]),
    _group("array", 0x6381, "Pressure actual value", "const",
           [("Actual agonist", 3, "ro", 0, True), ("Actual antagonist", 3, "ro", 0, True)]),
]
OBJECTS: list[ObjectEntry] = SCALARS + [e for g in GROUPS for e in g.entries]
"""Every entry, scalars and sub-indices alike: what the unit stores."""


def _variable(entry: ObjectEntry, node_id: int | None) -> Any:
    from canopen import objectdictionary as cod

    var = cod.ODVariable(entry.name, entry.index, entry.subindex)
    var.data_type = entry.data_type
    var.access_type = entry.access
    var.pdo_mappable = entry.pdo_mappable
    if entry.data_type == VISIBLE_STRING:
        var.default = entry.default  # type: ignore[assignment]  # canopen hints ints only
        return var
    if isinstance(entry.default, str):
        # canopen's EDS writer takes a raw default as it is: "$NODEID+0x200"
        var.default_raw = entry.default  # type: ignore[attr-defined]
        var.relative = True
    if node_id is not None or not isinstance(entry.default, str):
        var.default = entry.value_for(node_id or 0)
    if entry.low is not None:
        var.min = entry.low
    if entry.high is not None:
        var.max = entry.high
    return var


def build_od(node_id: int | None = None) -> Any:
    """The object dictionary as a ``canopen.ObjectDictionary`` (node-relative defaults
    resolved for ``node_id``; left as ``$NODEID+...`` for None, as in the EDS)."""
    from canopen import objectdictionary as cod

    dictionary = cod.ObjectDictionary()
    dictionary.node_id = node_id
    info = dictionary.device_information
    info.vendor_name, info.vendor_number = "handeye-hal", VENDOR_ID
    info.product_name, info.product_number = "Virtual servo-valve unit", PRODUCT
    info.revision_number = REVISION
    info.allowed_baudrates = {125_000, 250_000, 500_000, 1_000_000}
    info.simple_boot_up_slave = True
    # canopen hints these counts as bool; they are PDO counts
    info.nr_of_RXPDO = 1  # type: ignore[assignment]
    info.nr_of_TXPDO = 2  # type: ignore[assignment]
    for entry in SCALARS:
        dictionary.add_object(_variable(entry, node_id))
    for group in GROUPS:
        holder = (cod.ODRecord if group.kind == "record" else cod.ODArray)(group.name,
                                                                          group.index)
        for entry in group.entries:
            holder.add_member(_variable(entry, node_id))
        dictionary.add_object(holder)
    return dictionary


EDS_DATE = "12-19-2026"
"""Creation and modification date of the EDS (MM-DD-YYYY, CiA 306): fixed, so the same
object dictionary always gives the same file; change it with the dictionary."""

_FILE_INFO = {
    "FileName": "handeye-servo-valve.eds", "FileVersion": "1", "FileRevision": "1",
    "EDSVersion": "4.0", "Description": "Virtual servo-valve unit of handeye-hal, CiA 408 "
    "style: pressure set-points 0x6380, actual values 0x6381, CiA 406 position 0x6004",
    "CreationTime": "12:00AM", "CreationDate": EDS_DATE, "CreatedBy": "handeye-drivers",
    "ModificationTime": "12:00AM", "ModificationDate": EDS_DATE,
    "ModifiedBy": "handeye-drivers"}
_DEVICE_INFO = {"OrderCode": "handeye-servo-valve", "SimpleBootUpMaster": "0",
                "Granularity": "8", "DynamicChannelsSupported": "0", "GroupMessaging": "0",
                "LSS_Supported": "0"}


def eds_text() -> str:
    """The EDS file describing one node (CiA 306).

    canopen's ``export_od`` writes the objects; the file information and device keys
    CiA 306 asks for that it leaves out (file name, version, description, authors, order
    code, granularity, ...) are added, ``PDOMapping`` is written as 0/1, the dates are
    fixed (:data:`EDS_DATE`) and the file ends in one line end (eds-utils' ``eds-validate``
    passes on it; tested).
    """
    import configparser

    from canopen.objectdictionary import export_od

    buffer = io.StringIO()
    export_od(build_od(None), buffer, doc_type="eds")
    parser = configparser.ConfigParser(interpolation=None, strict=False)
    parser.optionxform = str  # type: ignore[assignment,method-assign]  # keys keep case
    parser.read_string(buffer.getvalue())
    parser["FileInfo"] = {**_FILE_INFO}
    for key, value in _DEVICE_INFO.items():
        parser["DeviceInfo"][key] = value
    for section in parser.sections():
        mapping = parser[section].get("PDOMapping")
        if mapping is not None:
            parser[section]["PDOMapping"] = str(int(mapping, 0))
    sections = [f"[{name}]\n" + "".join(f"{key}={value}\n" for key, value in
                                         parser[name].items())
                for name in parser.sections()]
    return "\n".join(sections)


def load_od(node_id: int) -> Any:
    """The object dictionary of node ``node_id`` as ``canopen`` reads it from the EDS
    (what any CANopen master sees)."""
    import canopen

    source = io.StringIO(eds_text())
    source.name = "handeye-servo-valve.eds"  # import_od picks the parser by the name
    return canopen.import_od(source, node_id=node_id)


def pascal_to_counts(p: float, supply: float) -> int:
    return round(p / supply * COUNTS)


def counts_to_pascal(counts: int, supply: float) -> float:
    return counts * supply / COUNTS


def radians_to_counts(angle: float) -> int:
    return round(angle / (2 * math.pi) * ENCODER_COUNTS)


def counts_to_radians(counts: int) -> float:
    return counts * 2 * math.pi / ENCODER_COUNTS
