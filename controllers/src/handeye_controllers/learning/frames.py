"""The framing of the stream between a controller and its learner process (no pickle).

A frame is a 4-byte little-endian payload length, one byte of kind and the payload:

``C``  configuration: UTF-8 JSON (network shape, memory spec, minimiser settings)
``W``  weights: float64 array, from the controller the initial weights; from the learner
       ``[training error, weights...]`` after each round
``S``  a sample: float64 array ``[quality, x..., y...]``
``F``  forget: drop every stored sample (the plant changed; no payload)
``Q``  stop

Arrays are raw little-endian float64 (``numpy.frombuffer``); JSON is parsed with
``json.loads``. A frame of an unknown kind or a wrong length is an error, never executed.
"""

from __future__ import annotations

import json
import struct
from typing import IO, Any

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["MAX_FRAME", "FrameError", "read_frame", "write_array", "write_forget",
           "write_json", "write_stop"]

MAX_FRAME = 64 * 1024 * 1024
"""Largest payload accepted [bytes]."""
_HEADER = struct.Struct("<IB")


class FrameError(ValueError):
    """A malformed frame: unknown kind, too long, or cut short."""


def _write(stream: IO[bytes], kind: bytes, payload: bytes) -> None:
    stream.write(_HEADER.pack(len(payload), kind[0]) + payload)
    stream.flush()


def write_json(stream: IO[bytes], data: dict[str, Any]) -> None:
    _write(stream, b"C", json.dumps(data).encode("utf-8"))


def write_array(stream: IO[bytes], kind: bytes, array: FloatArray) -> None:
    _write(stream, kind, np.ascontiguousarray(array, dtype="<f8").tobytes())


def write_stop(stream: IO[bytes]) -> None:
    _write(stream, b"Q", b"")


def write_forget(stream: IO[bytes]) -> None:
    _write(stream, b"F", b"")


def _read_exactly(stream: IO[bytes], n: int) -> bytes | None:
    chunks, left = [], n
    while left:
        chunk = stream.read(left)
        if not chunk:
            return None
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def read_frame(stream: IO[bytes]) -> tuple[str, Any] | None:
    """The next frame as (kind, JSON data or float64 array); None at the end of the stream."""
    header = _read_exactly(stream, _HEADER.size)
    if header is None:
        return None
    length, kind_byte = _HEADER.unpack(header)
    kind = chr(kind_byte)
    if kind not in "CWSQF":
        raise FrameError(f"unknown frame kind {kind_byte!r}")
    if length > MAX_FRAME or (kind in "WS" and length % 8) or (kind in "QF" and length):
        raise FrameError(f"frame {kind!r} of {length} bytes")
    payload = _read_exactly(stream, length) if length else b""
    if payload is None:
        raise FrameError(f"frame {kind!r} cut short")
    if kind == "C":
        return kind, json.loads(payload.decode("utf-8"))
    if kind in "QF":
        return kind, None
    return kind, np.frombuffer(payload, dtype="<f8").astype(float)
