"""The servo-valve unit's object dictionary, COB-IDs and codes (CiA 301 / CiA 408 / CiA 406 style).

One CANopen node per joint. The two tubes of the joint are the two sub-indices of the
pressure-control objects: sub-index 1 the agonist, 2 the antagonist. Pressures travel as
11-bit set-point counts over [0, supply] (the SoftArm's servo-drive resolution, thesis
6.1.2); angles as encoder counts of ``ENCODER_COUNTS`` per revolution.

The object table below is the single source: the EDS (``handeye valve eds``) is generated
from it, the device serves it, and the host reads it back with ``canopen.import_od``.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from typing import ClassVar

__all__ = [
    "COUNTS", "DEVICE_TYPE", "EMCY_CODES", "ENCODER_COUNTS", "MASTER_NODE_ID", "OBJECTS",
    "ObjectEntry", "State", "StatusBit", "ControlBit", "eds_text", "load_od",
]

PROFILE = 408
DEVICE_TYPE = PROFILE  # 0x1000: profile 408 in the low word, no additional information
COUNTS = 2047  # 11-bit set-point full scale
ENCODER_COUNTS = 2**14  # per revolution (CiA 406 position value)
MASTER_NODE_ID = 0x7F  # the host's heartbeat comes from 0x700 + 0x7F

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
    "pdo_length": 0x8210,  # a PDO of the wrong length
    "reset": 0x0000,  # error reset / no error
}


@dataclass(frozen=True)
class ObjectEntry:
    """One object (index, sub-index) of the dictionary."""

    index: int
    subindex: int
    name: str
    data_type: int  # CiA 301 data type: 2 INTEGER8, 3 INTEGER16, 4 INTEGER32, 5-7 UNSIGNED8-32
    access: str  # "ro", "rw", "const"
    default: int | str
    pdo_mappable: bool = False
    low: int | None = None
    high: int | None = None

    @property
    def size(self) -> int:
        return {2: 1, 3: 2, 4: 4, 5: 1, 6: 2, 7: 4}[self.data_type]

    @property
    def signed(self) -> bool:
        return self.data_type in (2, 3, 4)


def _array(index: int, name: str, entries: list[tuple[str, int, str, int | str, bool]]
           ) -> list[ObjectEntry]:
    out = [ObjectEntry(index, 0, f"{name} highest sub-index", 5, "const", len(entries))]
    for sub, (sub_name, dtype, access, default, mappable) in enumerate(entries, start=1):
        out.append(ObjectEntry(index, sub, sub_name, dtype, access, default, mappable))
    return out


OBJECTS: list[ObjectEntry] = [
    ObjectEntry(0x1000, 0, "Device type", 7, "ro", DEVICE_TYPE),
    ObjectEntry(0x1001, 0, "Error register", 5, "ro", 0),
    ObjectEntry(0x1017, 0, "Producer heartbeat time", 6, "rw", 100),
    *_array(0x1016, "Consumer heartbeat time",
            [("Consumer heartbeat time 1", 7, "rw", 0, False)]),
    *_array(0x1400, "RPDO1 communication",
            [("COB-ID", 7, "rw", "$NODEID+0x200", False),
             ("Transmission type", 5, "rw", 1, False)]),
    *_array(0x1600, "RPDO1 mapping",
            [("Set-point agonist", 7, "rw", 0x63800110, False),
             ("Set-point antagonist", 7, "rw", 0x63800210, False),
             ("Control word", 7, "rw", 0x60400010, False)]),
    *_array(0x1800, "TPDO1 communication",
            [("COB-ID", 7, "rw", "$NODEID+0x180", False),
             ("Transmission type", 5, "rw", 1, False)]),
    *_array(0x1A00, "TPDO1 mapping",
            [("Actual agonist", 7, "rw", 0x63810110, False),
             ("Actual antagonist", 7, "rw", 0x63810210, False),
             ("Status word", 7, "rw", 0x60410010, False)]),
    *_array(0x1801, "TPDO2 communication",
            [("COB-ID", 7, "rw", "$NODEID+0x280", False),
             ("Transmission type", 5, "rw", 1, False)]),
    *_array(0x1A01, "TPDO2 mapping", [("Position value", 7, "rw", 0x60040020, False)]),
    ObjectEntry(0x2000, 0, "Watchdog SYNC periods", 6, "rw", 10, low=1, high=10000),
    ObjectEntry(0x2001, 0, "Safe state", 5, "rw", 0, low=0, high=1),  # 0 hold, 1 vent
    ObjectEntry(0x2002, 0, "Supply pressure", 7, "ro", 600000),  # Pa
    ObjectEntry(0x2003, 0, "Malformed frame count", 7, "ro", 0),
    ObjectEntry(0x2004, 0, "Lock-step period", 7, "rw", 20000, low=100, high=10_000_000),  # us
    ObjectEntry(0x6004, 0, "Position value", 4, "ro", 0, pdo_mappable=True),
    ObjectEntry(0x6040, 0, "Device control word", 6, "rw", 0, pdo_mappable=True),
    ObjectEntry(0x6041, 0, "Status word", 6, "ro", 0, pdo_mappable=True),
    ObjectEntry(0x6042, 0, "Device mode", 2, "rw", 1, low=1, high=1),  # 1: set-point via bus
    *_array(0x6380, "Pressure set-point",
            [("Set-point agonist", 3, "rw", 0, True),
             ("Set-point antagonist", 3, "rw", 0, True)]),
    *_array(0x6381, "Pressure actual value",
            [("Actual agonist", 3, "ro", 0, True), ("Actual antagonist", 3, "ro", 0, True)]),
]


def eds_text() -> str:
    """The EDS file describing the node (CiA 306 format)."""
    lines = [
        "[FileInfo]", "FileName=handeye-servo-valve.eds", "FileVersion=1", "FileRevision=0",
        "EDSVersion=4.0", "Description=handeye-hal virtual servo-valve unit (CiA 408 style)",
        "CreatedBy=handeye-hal", "", "[DeviceInfo]", "VendorName=handeye-hal",
        "ProductName=Virtual servo-valve unit", "BaudRate_125=1", "BaudRate_250=1",
        "BaudRate_500=1", "BaudRate_1000=1", "SimpleBootUpSlave=1", "Granularity=8",
        "NrOfRXPDO=1", "NrOfTXPDO=2", "LSS_Supported=0", "",
    ]
    indices = sorted({o.index for o in OBJECTS})
    mandatory = [i for i in indices if i in (0x1000, 0x1001)]
    optional = [i for i in indices if (i not in mandatory and i < 0x2000) or i >= 0x6000]
    manufacturer = [i for i in indices if 0x2000 <= i < 0x6000]
    for title, group in (("MandatoryObjects", mandatory), ("OptionalObjects", optional),
                         ("ManufacturerObjects", manufacturer)):
        lines.append(f"[{title}]")
        lines.append(f"SupportedObjects={len(group)}")
        lines += [f"{k}=0x{index:04X}" for k, index in enumerate(group, start=1)]
        lines.append("")
    for index in indices:
        entries = [o for o in OBJECTS if o.index == index]
        if len(entries) == 1 and entries[0].subindex == 0:
            lines += [f"[{index:04X}]", *_entry_lines(entries[0], 0x7), ""]
        else:
            name = entries[0].name.replace(" highest sub-index", "")
            lines += [f"[{index:04X}]", f"ParameterName={name}", "ObjectType=0x8",
                      f"SubNumber={len(entries)}", ""]
            for entry in entries:
                lines += [f"[{index:04X}sub{entry.subindex}]", *_entry_lines(entry, 0x7), ""]
    return "\n".join(lines)


def _entry_lines(entry: ObjectEntry, object_type: int) -> list[str]:
    default = entry.default if isinstance(entry.default, str) else f"0x{entry.default:X}" \
        if entry.default >= 0 else str(entry.default)
    lines = [f"ParameterName={entry.name}", f"ObjectType=0x{object_type:X}",
             f"DataType=0x{entry.data_type:04X}", f"AccessType={entry.access}",
             f"DefaultValue={default}", f"PDOMapping={int(entry.pdo_mappable)}"]
    if entry.low is not None:
        lines.append(f"LowLimit={entry.low}")
    if entry.high is not None:
        lines.append(f"HighLimit={entry.high}")
    return lines


def load_od(node_id: int):  # type: ignore[no-untyped-def]
    """The object dictionary as ``canopen`` reads it from the generated EDS."""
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
