"""``run.mcap``: a run for Foxglove and PlotJuggler, written with the ``mcap`` library.

Channels, all JSON-encoded with JSON schemas (Foxglove knows the ``foxglove.*`` ones and
shows them with no set-up):

* ``/signals`` (``handeye.Signals``): every declared signal of a tick as one message,
  named as in ``log.csv`` (vectors as arrays; NaN as null);
* ``/camera`` (``foxglove.CompressedImage``): each new camera frame, JPEG;
* ``/tf`` (``foxglove.FrameTransforms``): the plant's ground-truth poses
  (``Plant.poses``), where it has them;
* ``/can`` (``handeye.CanFrame``): the frames of a CAN run's bus trace, added at the end;
* metadata ``config`` (the resolved scenario) at the start, ``metrics`` and ``manifest``
  at the end.

Log time is the simulated time. A writer thread encodes and writes the messages (the
frames' JPEG and zstd release the interpreter, so on two cores the loop hardly waits; a
bounded queue holds it back if the writer falls behind, so nothing is dropped). Messages
go into zstd chunks of ``chunk_size`` bytes as they come, so a run killed mid-way leaves
every closed chunk readable (``mcap.stream_reader.StreamReader`` reads them; the summary
at the end makes the file seekable). Extra ``recording``; pillow (with matplotlib)
encodes the frames.
"""

from __future__ import annotations

import base64
import io
import json
import math
import queue
import threading
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.signals import Signal
from handeye_hal.types import Frame

__all__ = ["McapLog", "can_messages"]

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
    "handeye.CanFrame": {"type": "object", "properties": {
        "timestamp": {"type": "number"}, "id": {"type": "integer"},
        "extended": {"type": "boolean"}, "data": {"type": "string"}}},
}


def _stamp(t: float) -> dict[str, int]:
    ns = round(t * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _plain(value: Any) -> Any:
    """JSON-ready: arrays as (nested) lists, NaN and infinities as null."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        x = float(array)
        return x if math.isfinite(x) else None
    return [_plain(v) for v in array]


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


class McapLog:
    """Writes ``run.mcap`` as a run goes.

    Parameters
    ----------
    path : Path
    signals : sequence of Signal
        The run's declared signals (qualified names).
    config : str
        The resolved scenario (TOML), as the ``config`` metadata.
    chunk_size : int
        Bytes per chunk: what a killed run can lose at most.
    """

    def __init__(self, path: Path, signals: Sequence[Signal], config: str, *,
                 chunk_size: int = 256 * 1024) -> None:
        try:
            from mcap.writer import Writer
        except ImportError as exc:
            raise ConfigError("MCAP recording needs the `mcap` package: pip install "
                              "'handeye-hal[recording]'", path="recording.mcap") from exc
        self._file: BinaryIO = open(path, "wb")  # noqa: SIM115 (closed in finish)
        self._writer = Writer(self._file, chunk_size=chunk_size)
        self._writer.start(profile="", library="handeye-hal")
        self._signals = tuple(signals)
        schema = {"type": "object", "properties": {
            s.name: ({"type": ["number", "null"]} if not s.shape else
                     {"type": "array"}) | {"description": f"{s.description} [{s.unit}]"}
            for s in self._signals}}
        self._channels = {"/signals": self._channel("/signals", "handeye.Signals", schema)}
        for topic, name in (("/camera", "foxglove.CompressedImage"),
                            ("/tf", "foxglove.FrameTransforms"), ("/can", "handeye.CanFrame")):
            self._channels[topic] = self._channel(topic, name, SCHEMAS[name])
        self._writer.add_metadata("config", {"scenario.toml": config})
        self._sequence = -1
        self._closed = False
        self._queue: queue.Queue[tuple[str, float, Any] | None] = queue.Queue(maxsize=64)
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, name="mcap-writer", daemon=True)
        self._thread.start()

    def _drain(self) -> None:
        """The writer thread: encode and write what the loop queued, in order."""
        while (item := self._queue.get()) is not None:
            topic, t, content = item
            try:
                self._add(topic, t, content() if callable(content) else content)
            except BaseException as exc:  # reported by the next append, or finish
                self._failure = exc

    def _put(self, topic: str, t: float, content: Any) -> None:
        if self._failure is not None:
            raise OSError(f"writing run.mcap failed: {self._failure}") from self._failure
        self._queue.put((topic, t, content))

    def _channel(self, topic: str, name: str, schema: dict[str, Any]) -> int:
        schema_id = self._writer.register_schema(name=name, encoding="jsonschema",
                                                 data=json.dumps(schema).encode())
        return self._writer.register_channel(topic=topic, message_encoding="json",
                                             schema_id=schema_id)

    def _add(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        ns = round(t * 1e9)
        self._writer.add_message(self._channels[topic], log_time=ns, publish_time=ns,
                                 data=json.dumps(message, separators=(",", ":")).encode())

    def append(self, t: float, values: Mapping[str, Any], frame: Frame | None = None,
               poses: Mapping[str, FloatArray] | None = None) -> None:
        """One tick: its signals, the frame if it is new, the plant's poses."""
        copied = {name: np.array(v, dtype=float) for name, v in values.items()}
        self._put("/signals", t, lambda: {name: _plain(v) for name, v in copied.items()})
        if frame is not None and frame.sequence != self._sequence:
            self._sequence = frame.sequence
            image, stamp = frame.image, frame.t  # frames are read-only: no copy needed
            self._put("/camera", stamp, lambda: {
                "timestamp": _stamp(stamp), "frame_id": "camera", "format": "jpeg",
                "data": _jpeg(image)})
        if poses:
            self._put("/tf", t, {"transforms": [
                {"timestamp": _stamp(t), "parent_frame_id": "base", "child_frame_id": name,
                 "translation": dict(zip("xyz", map(float, pose[:3, 3]), strict=True)),
                 "rotation": quaternion(pose[:3, :3])} for name, pose in poses.items()]})

    def add_can(self, frames: Iterable[tuple[float, int, bool, bytes]], start: float) -> int:
        """CAN frames (wall timestamp, id, extended, data), their times counted from
        ``start`` (the run's first frame); returns how many."""
        count = 0
        for stamp, arbitration_id, extended, data in frames:
            self._put("/can", max(0.0, stamp - start), {
                "timestamp": stamp, "id": arbitration_id, "extended": extended,
                "data": data.hex()})
            count += 1
        return count

    def finish(self, metadata: Mapping[str, Mapping[str, Any]]) -> None:
        """Write the metadata (e.g. ``metrics``, ``manifest``) and the summary; close."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        self._thread.join()
        try:
            if self._failure is not None:
                raise OSError(f"writing run.mcap failed: {self._failure}") from self._failure
            for name, fields in metadata.items():
                self._writer.add_metadata(name, {k: json.dumps(v) for k, v in fields.items()})
            self._writer.finish()
        finally:
            self._file.close()


def _jpeg(image: np.ndarray) -> str:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="JPEG", quality=90)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def can_messages(path: Path) -> tuple[list[tuple[float, int, bool, bytes]], float]:
    """The frames of a bus trace python-can can read (``can.log``), and the first's time;
    none without python-can or the file."""
    if not path.is_file():
        return [], 0.0
    try:
        import can
    except ImportError:
        return [], 0.0
    frames = [(float(m.timestamp), int(m.arbitration_id), bool(m.is_extended_id),
               bytes(m.data)) for m in can.LogReader(str(path))]
    return frames, (frames[0][0] if frames else 0.0)
