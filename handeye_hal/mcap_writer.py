"""The process that writes ``run.mcap`` (``python -m handeye_hal.mcap_writer PATH CHUNK``).

:class:`~handeye_hal.mcap_log.McapLog` starts it and streams the run to its standard input
as framed records; here they are encoded (JSON, JPEG) and written with the ``mcap``
library, in a process of its own so that none of that work holds the control loop's
interpreter (measured: a writer thread made the OSCAR positioning run 1.4-1.6× slower).
When its input ends without the closing record (the run was killed), it still finishes
the file, so it stays seekable.

With ``--live HOST:PORT`` it also serves every message it writes, on the same topics with
the same schemas and the same JSON, over the Foxglove WebSocket protocol (foxglove-sdk):
one encoder for the file and the live view. It prints ``live ws://HOST:PORT`` once the
server listens (port 0: the port it got).

A record: kind (1 byte), time [s] (float64), payload length (uint32), payload.
``H`` JSON header (signals, config, chunk size); ``S`` the tick's signals (float64, the
header's layout); ``F`` a camera frame (uint32 height, width, channels, then the pixels);
``P`` poses (float64 (n, 4, 4), names from the last ``N``; poses named ``link/...`` are
also drawn as the arm on ``/arm``); ``N`` JSON pose names;
``C`` JSON CAN frames (log time, wall stamp, id, extended, hex data); ``M`` JSON
metadata; ``E`` the end.
"""

from __future__ import annotations

import base64
import json
import math
import struct
import sys
from typing import Any, BinaryIO

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.plant import LINK_PREFIX  # poses named so, base to tip: /arm draws them

__all__ = ["HEADER", "SCHEMAS", "arm_scene", "main", "quaternion"]

HEADER = struct.Struct("<cdI")

_TIME = {"type": "object", "properties": {"sec": {"type": "integer"},
                                           "nsec": {"type": "integer"}}}
_VECTOR = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.CompressedImage": {"type": "object", "properties": {
        "timestamp": _TIME, "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"}}},
    "foxglove.FrameTransforms": {"type": "object", "properties": {"transforms": {
        "type": "array", "items": {"type": "object", "properties": {
            "timestamp": _TIME, "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"}, "translation": _VECTOR,
            "rotation": {"type": "object",
                         "properties": {k: {"type": "number"} for k in "xyzw"}}}}}}},
    "foxglove.SceneUpdate": {"type": "object", "properties": {
        "deletions": {"type": "array"}, "entities": {"type": "array", "items": {
            "type": "object", "properties": {
                "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
                "lifetime": _TIME, "frame_locked": {"type": "boolean"},
                "lines": {"type": "array"}, "spheres": {"type": "array"}}}}}},
    "handeye.CanFrame": {"type": "object", "properties": {
        "timestamp": {"type": "number"}, "id": {"type": "integer"},
        "extended": {"type": "boolean"}, "data": {"type": "string"}}},
}


_ARM_COLOUR = {"r": 1.0, "g": 0.55, "b": 0.1, "a": 1.0}
_IDENTITY = {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
             "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def arm_scene(t: float, origins: list[FloatArray]) -> dict[str, Any]:
    """The arm as a ``foxglove.SceneUpdate``: a line from the base through every link's
    origin (3,) [m] and a sphere at each, in the base frame (entity ``arm``, replaced by
    the next message)."""
    points = [{"x": 0.0, "y": 0.0, "z": 0.0}] + [
        dict(zip("xyz", map(float, p), strict=True)) for p in origins]
    return {"deletions": [], "entities": [{
        "timestamp": _stamp(t), "frame_id": "base", "id": "arm",
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": [],
        "arrows": [], "cubes": [], "cylinders": [], "triangles": [], "texts": [],
        "models": [],
        "lines": [{"type": 0, "pose": _IDENTITY, "thickness": 0.03,
                   "scale_invariant": False, "points": points, "color": _ARM_COLOUR,
                   "colors": [], "indices": []}],
        "spheres": [{"pose": {"position": p, "orientation": _IDENTITY["orientation"]},
                     "size": {"x": 0.05, "y": 0.05, "z": 0.05}, "color": _ARM_COLOUR}
                    for p in points]}]}


def _stamp(t: float) -> dict[str, int]:
    ns = round(t * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _json_values(flat: FloatArray) -> list[float | None]:
    """``flat`` as a list for JSON, NaN and infinities as null (vectorised: this runs for
    every tick, in the writer thread, and holds the interpreter lock the loop needs)."""
    values: list[float | None] = flat.tolist()
    for i in np.flatnonzero(~np.isfinite(flat)):
        values[i] = None
    return values


def quaternion(rotation: FloatArray) -> dict[str, float]:
    """The unit quaternion (x, y, z, w) of a rotation matrix (3, 3)."""
    m = np.asarray(rotation, dtype=float)
    w = math.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2])) / 2,
                      m[2, 1] - m[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2])) / 2,
                      m[0, 2] - m[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2])) / 2,
                      m[1, 0] - m[0, 1])
    return {"x": x, "y": y, "z": z, "w": w}


def _jpeg(image: np.ndarray) -> str:
    """The frame (RGB or grey) as base64 JPEG. OpenCV encodes without holding the
    interpreter lock (Pillow holds it: measured, the loop ran at half speed beside it)."""
    import cv2

    cv2.setNumThreads(1)  # this process's work is one frame at a time; the loop needs a core
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)  # OpenCV writes BGR
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])
    if not ok:
        raise OSError("OpenCV could not encode a camera frame as JPEG")
    return base64.b64encode(data.tobytes()).decode("ascii")


def _read(stream: BinaryIO, n: int) -> bytes | None:
    data = stream.read(n)
    return data if len(data) == n else None


_SCHEMA_OF = {"/camera": "foxglove.CompressedImage", "/tf": "foxglove.FrameTransforms",
              "/arm": "foxglove.SceneUpdate", "/can": "handeye.CanFrame"}
"""The schema of each topic besides /signals."""


class _Writer:
    """Turns the records into the file's channels and messages."""

    def __init__(self, path: str, header: dict[str, Any], live: Any = None) -> None:
        from mcap.writer import Writer

        self._live = live  # a foxglove.Context the live server sends, or None
        self._live_channels: dict[str, Any] = {}
        self._file = open(path, "wb")  # noqa: SIM115 (closed in finish)
        self._writer = Writer(self._file, chunk_size=int(header["chunk_size"]))
        self._writer.start(profile="", library="handeye-hal")
        self._layout: list[tuple[str, int, tuple[int, ...]]] = []
        offset = 0
        properties = {}
        for name, shape, unit, description in header["signals"]:
            self._layout.append((name, offset, tuple(shape)))
            offset += math.prod(shape)
            properties[name] = ({"type": ["number", "null"]} if not shape else
                                {"type": "array"}) | {"description": f"{description} [{unit}]"}
        schema = {"type": "object", "properties": properties}
        self._channels = {"/signals": self._channel("/signals", "handeye.Signals", schema)}
        self._writer.add_metadata("config", {"scenario.toml": header["config"]})
        self._pose_names: list[str] = []

    def _channel(self, topic: str, name: str, schema: dict[str, Any]) -> int:
        data = json.dumps(schema).encode()
        schema_id = self._writer.register_schema(name=name, encoding="jsonschema", data=data)
        if self._live is not None:
            import foxglove

            self._live_channels[topic] = foxglove.Channel(
                topic, schema=foxglove.Schema(name=name, encoding="jsonschema", data=data),
                message_encoding="json", context=self._live)
        return self._writer.register_channel(topic=topic, message_encoding="json",
                                             schema_id=schema_id)

    def _add(self, topic: str, t: float, message: Any) -> None:
        if topic not in self._channels:  # declared with its first message: no empty channels
            name = _SCHEMA_OF[topic]
            self._channels[topic] = self._channel(topic, name, SCHEMAS[name])
        ns = round(t * 1e9)
        data = json.dumps(message, separators=(",", ":")).encode()
        self._writer.add_message(self._channels[topic], log_time=ns, publish_time=ns, data=data)
        live = self._live_channels.get(topic)
        if live is not None:
            live.log(data, log_time=ns)

    def record(self, kind: bytes, t: float, payload: bytes) -> None:
        if kind == b"S":
            self._add("/signals", t, self._signals(np.frombuffer(payload, dtype="<f8")))
        elif kind == b"F":
            height, width, channels = struct.unpack_from("<III", payload)
            pixels = np.frombuffer(payload, dtype=np.uint8, offset=12)
            image = pixels.reshape((height, width, channels) if channels > 1
                                   else (height, width))
            self._add("/camera", t, {"timestamp": _stamp(t), "frame_id": "camera",
                                     "format": "jpeg", "data": _jpeg(image)})
        elif kind == b"N":
            self._pose_names = json.loads(payload)
        elif kind == b"P":
            poses = np.frombuffer(payload, dtype="<f8").reshape(-1, 4, 4)
            self._add("/tf", t, {"transforms": [
                {"timestamp": _stamp(t), "parent_frame_id": "base", "child_frame_id": name,
                 "translation": dict(zip("xyz", map(float, pose[:3, 3]), strict=True)),
                 "rotation": quaternion(pose[:3, :3])}
                for name, pose in zip(self._pose_names, poses, strict=True)]})
            links = [pose[:3, 3] for name, pose in zip(self._pose_names, poses, strict=True)
                     if name.startswith(LINK_PREFIX)]
            if links:
                self._add("/arm", t, arm_scene(t, links))
        elif kind == b"C":
            for log_time, stamp, arbitration_id, extended, data in json.loads(payload):
                self._add("/can", log_time, {"timestamp": stamp, "id": arbitration_id,
                                             "extended": extended, "data": data})
        elif kind == b"M":
            for name, fields in json.loads(payload).items():
                self._writer.add_metadata(name, {k: json.dumps(v) for k, v in fields.items()})
        else:
            raise ValueError(f"unknown record kind {kind!r}")

    def _signals(self, flat: FloatArray) -> dict[str, Any]:
        values = _json_values(flat)
        message: dict[str, Any] = {}
        for name, offset, shape in self._layout:
            if not shape:
                message[name] = values[offset]
            elif len(shape) == 1:
                message[name] = values[offset:offset + shape[0]]
            else:  # nested lists of the signal's shape
                block = np.array(values[offset:offset + math.prod(shape)], dtype=object)
                message[name] = block.reshape(shape).tolist()
        return message

    def finish(self) -> None:
        try:
            self._writer.finish()
        finally:
            self._file.close()


def main(argv: list[str] | None = None) -> int:
    """Write the file at ``argv[0]`` from the records on standard input."""
    import signal

    # the run stops us, by its end record or by closing our input: a Ctrl-C, SIGTERM,
    # SIGHUP (a closed terminal) or SIGQUIT sent to the whole process group must not cut
    # the file short
    for name in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    args = argv if argv is not None else sys.argv[1:]
    path = args[0]
    live, server = None, None
    if len(args) == 3 and args[1] == "--live":
        import foxglove

        host, _, port = args[2].rpartition(":")
        live = foxglove.Context()
        server = foxglove.start_server(name="handeye-hal run", host=host, port=int(port),
                                       context=live)
        print(f"live ws://{host}:{server.port}", flush=True)
    stream = sys.stdin.buffer
    writer: _Writer | None = None
    while (head := _read(stream, HEADER.size)) is not None:
        kind, t, length = HEADER.unpack(head)
        payload = _read(stream, length)
        if payload is None:
            break  # cut off mid-record: the run died
        if kind == b"H":
            writer = _Writer(path, json.loads(payload), live)
        elif kind == b"E":
            break
        elif writer is not None:
            writer.record(kind, t, payload)
    if writer is not None:
        writer.finish()
    if server is not None:
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
