"""The rig protocol's wire format (version 2): msgpack messages with checked contents.

A request is a map ``{"v": 2, "id": n, "ops": [op, ...]}``, each op a map with its name
under ``"op"`` and its arguments; the server runs the ops in order and answers
``{"v": 2, "id": n, "results": [result, ...]}`` (one result per op, ``None`` for ops
without one) or, at the first op that fails, ``{"v": 2, "id": n, "error": {"kind": ...,
"message": ..., "op": index}}``. :data:`OPS` is the schema of every op's arguments; a
message with another version, an unknown op, a missing, unexpected or mistyped argument is
refused before anything runs (:class:`WireError`). docs/rigs.md lists them.

Arrays travel as msgpack extension type 1: one byte for the dtype (its index in
:data:`DTYPES`: little-endian float64, int64, uint8, bool), one for the number of axes,
each size as a little-endian int64, then the data in C order; floats are float64, so values
arrive bit for bit. Nothing is pickled or evaluated: decoding builds only maps,
lists, strings, numbers and these arrays, and refuses a message larger than
:data:`MAX_BYTES`.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from typing import Any

import msgpack
import numpy as np

from handeye_hal.errors import HandeyeError

__all__ = ["DTYPES", "KEEPALIVE_SUFFIX", "MAX_BYTES", "OPS", "VERSION", "WireError",
           "check_request", "decode", "encode"]

VERSION = 2
"""The protocol version this side speaks (2: the master's keep-alive, ``alive``)."""
KEEPALIVE_SUFFIX = b".alive"
"""The master's keep-alive socket has the master's identity and this suffix."""

MAX_BYTES = 64 * 1024 * 1024
"""Largest message accepted [bytes] (a 4K colour frame is 25 MB)."""

DTYPES = ("<f8", "<i8", "|u1", "|b1")
ARRAY_EXT = 1


class WireError(HandeyeError, ValueError):
    """A message that is not a well-formed message of this protocol version."""


_CODES = {dtype: code for code, dtype in enumerate(DTYPES)}
_HEADER = struct.Struct("<BB")  # dtype code, number of axes; then each size as "<q"


def _default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        array = value
        if array.dtype.kind == "f":
            array = array.astype("<f8", copy=False)
        elif array.dtype.kind in "iu" and array.dtype != np.uint8:
            array = array.astype("<i8", copy=False)
        code = _CODES.get(array.dtype.str)
        if code is None:
            raise WireError(f"cannot send an array of dtype {array.dtype}")
        header = _HEADER.pack(code, array.ndim) + struct.pack(f"<{array.ndim}q", *array.shape)
        return msgpack.ExtType(ARRAY_EXT, header + np.ascontiguousarray(array).tobytes())
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    raise WireError(f"cannot send a {type(value).__name__}")


def _ext_hook(code: int, data: bytes) -> Any:
    """An array: dtype code and number of axes (one byte each), the sizes (int64 each),
    then the data, C order."""
    if code != ARRAY_EXT:
        raise WireError(f"unknown extension type {code}")
    if len(data) < _HEADER.size:
        raise WireError("an array without its header")
    kind, ndim = _HEADER.unpack_from(data)
    if kind >= len(DTYPES):
        raise WireError(f"an array of dtype code {kind}; expected one of {', '.join(DTYPES)}")
    start = _HEADER.size + 8 * ndim
    if len(data) < start:
        raise WireError(f"an array of {ndim} axes without their sizes")
    shape = struct.unpack_from(f"<{ndim}q", data, _HEADER.size)
    dtype = np.dtype(DTYPES[kind])
    if any(n < 0 for n in shape) or len(data) - start != math.prod(shape) * dtype.itemsize:
        raise WireError(f"an array of shape {shape} and dtype {dtype.str} with "
                        f"{len(data) - start} bytes of data")
    return np.frombuffer(data, dtype=dtype, offset=start).reshape(shape).copy()


def encode(message: Mapping[str, Any]) -> bytes:
    """One message as bytes (the version added)."""
    return msgpack.packb({"v": VERSION, **message}, default=_default, use_bin_type=True)


def decode(data: bytes) -> dict[str, Any]:
    """A message from bytes: a map with this protocol's version.

    Raises
    ------
    WireError
        Not msgpack, not a map, too large, with foreign extension types, or of another
        version (the message says which).
    """
    if len(data) > MAX_BYTES:
        raise WireError(f"a message of {len(data)} bytes, more than the {MAX_BYTES} allowed")
    try:
        message = msgpack.unpackb(data, raw=False, ext_hook=_ext_hook, strict_map_key=True)
    except WireError:
        raise
    except (ValueError, TypeError, msgpack.UnpackException, RecursionError) as exc:
        raise WireError(f"not a msgpack message ({type(exc).__name__}: {exc})") from exc
    if not isinstance(message, dict):
        raise WireError(f"a message must be a map, got {type(message).__name__}")
    version = message.get("v")
    if version != VERSION:
        raise WireError(f"protocol version {version!r}, but this side speaks version "
                        f"{VERSION}; install the same handeye-hal release on both computers")
    return message


Number = (int, float)
Array = np.ndarray
Optional = type(None)

OPS: dict[str, dict[str, tuple[type, ...]]] = {
    "hello": {"client": (str,), "mode": (str,)},
    "reset": {"seed": (int, Optional)},
    "step": {"dt": Number},
    "sense": {"truth": (bool,)},
    "command": {"mode": (str,), "values": (Array,)},
    "pressures": {"values": (Array,)},
    "gripper": {"active": (bool,)},
    "truth": {},
    "poses": {},
    "time": {},
    "adjust": {"name": (str,), "value": Number},
    "call": {"method": (str,), "args": (list,)},
    "get_state": {},
    "set_state": {"state": (dict,)},
    "bye": {},
    "alive": {},
}
"""Every op and the types of its arguments (all required, no others allowed)."""


def check_request(message: Mapping[str, Any]) -> tuple[int, list[dict[str, Any]]]:
    """The request's id and ops, each checked against :data:`OPS`.

    Raises
    ------
    WireError
    """
    request_id, ops = message.get("id"), message.get("ops")
    if not isinstance(request_id, int) or isinstance(request_id, bool):
        raise WireError(f"a request needs an integer id, got {request_id!r}")
    if not isinstance(ops, list) or not ops:
        raise WireError("a request needs a non-empty list of ops")
    for k, op in enumerate(ops):
        if not isinstance(op, dict) or not isinstance(op.get("op"), str):
            raise WireError(f"op {k} is not a map with a name under 'op'")
        schema = OPS.get(op["op"])
        if schema is None:
            raise WireError(f"op {k}: unknown op {op['op']!r}; expected one of "
                            f"{', '.join(OPS)}")
        given = set(op) - {"op"}
        if given != set(schema):
            missing, extra = sorted(set(schema) - given), sorted(given - set(schema))
            raise WireError(f"op {k} ({op['op']}): " + "; ".join(
                part for part in (f"missing {', '.join(missing)}" if missing else "",
                                  f"unexpected {', '.join(extra)}" if extra else "") if part))
        for name, types in schema.items():
            value = op[name]
            if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
                wanted = " or ".join("array" if t is np.ndarray else "nil" if t is Optional
                                     else t.__name__ for t in types)
                raise WireError(f"op {k} ({op['op']}): {name} must be {wanted}, got "
                                f"{type(value).__name__}")
    return request_id, ops
