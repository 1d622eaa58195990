"""Bus load of the servo-valve protocol on a classic CAN bus (worst-case bit stuffing)."""

from __future__ import annotations

__all__ = ["bus_load", "frame_bits"]


def frame_bits(data_bytes: int) -> int:
    """Bits of a standard (11-bit ID) data frame with worst-case stuffing.

    ``8s + 47 + floor((34 + 8s − 1)/4)`` for s data bytes: 135 bits for 8 bytes.

    >>> frame_bits(8), frame_bits(0)
    (135, 55)
    """
    return 8 * data_bytes + 47 + (34 + 8 * data_bytes - 1) // 4


def bus_load(nodes: int, period: float, heartbeat_time: float, bitrate: int) -> dict[str, float]:
    """Bits per second and load fraction of ``nodes`` units at one SYNC per ``period`` [s].

    Per period: one SYNC (0 bytes) and per node an RPDO (6 bytes), TPDO1 (6) and TPDO2 (4);
    per heartbeat time: one 1-byte heartbeat per node and one from the host.
    """
    per_period = frame_bits(0) + nodes * (2 * frame_bits(6) + frame_bits(4))
    bits_per_second = per_period / period + (nodes + 1) * frame_bits(1) / heartbeat_time
    return {"nodes": nodes, "period_s": period, "bitrate": bitrate,
            "bits_per_second": bits_per_second, "load": bits_per_second / bitrate,
            "frames_per_second": (1 + 3 * nodes) / period + (nodes + 1) / heartbeat_time}
