"""``run.mcap``: a run for Foxglove and PlotJuggler, written with the ``mcap`` library.

Channels, all JSON-encoded with JSON schemas (Foxglove knows the ``foxglove.*`` ones and
shows them with no set-up):

* ``/signals`` (``handeye.Signals``): every declared signal of a tick as one message,
  named as in ``log.csv`` (vectors as arrays; NaN as null);
* ``/camera`` (``foxglove.CompressedImage``): each new camera frame, JPEG;
* ``/tf`` (``foxglove.FrameTransforms``): the plant's ground-truth poses
  (``Plant.poses``), where it has them;
* ``/arm`` (``foxglove.SceneUpdate``): the arm drawn from its link frames (the poses named
  ``link/<name>``, base to tip: a line through their origins, a sphere at each);
* ``/can`` (``handeye.CanFrame``): the frames of a CAN run's bus trace, added at the end;
* metadata ``config`` (the resolved scenario) at the start, ``metrics`` and ``manifest``
  at the end.

Log time is the simulated time. The loop only hands each tick's values, frame and poses as
raw arrays through a pipe to a writer process (:mod:`handeye_hal.mcap_writer`), which
encodes and writes them; the pipe holds the loop back if the writer falls behind, so
nothing is dropped. Messages go into zstd chunks of ``chunk_size`` bytes as they come, and
a writer whose run was killed still finishes the file. Extra ``recording`` (mcap, and
OpenCV to encode the frames).
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.mcap_writer import HEADER
from handeye_hal.signals import Signal
from handeye_hal.types import Frame

if TYPE_CHECKING:
    from handeye_hal.session import TickRecord

__all__ = ["McapLog", "can_messages"]


class McapLog:
    """Writes ``run.mcap`` as a run goes, through a writer process.

    Parameters
    ----------
    path : Path
    signals : sequence of Signal
        The run's declared signals (qualified names).
    config : str
        The resolved scenario (TOML), as the ``config`` metadata.
    chunk_size : int
        Bytes per chunk: what a killed writer can lose at most.
    poses : callable, optional
        The plant's named poses now (name -> (4, 4) [m]), read by :meth:`record` every tick.
    live : str
        ``HOST:PORT`` to stream the same channels on, live, over the Foxglove WebSocket
        protocol (extra ``live``: foxglove-sdk); empty: none. :attr:`live_url` names it.
    """

    def __init__(self, path: Path, signals: Sequence[Signal], config: str, *,
                 chunk_size: int = 256 * 1024,
                 poses: Callable[[], Mapping[str, FloatArray]] | None = None,
                 live: str = "") -> None:
        self._poses = poses
        try:
            import cv2  # noqa: F401 (the writer needs both)
            import mcap  # noqa: F401
        except ImportError as exc:
            raise ConfigError(f"MCAP recording needs {exc.name or str(exc)!r}: pip install "
                              "'handeye-hal[recording]'", path="recording.mcap") from exc
        Path(path).open("wb").close()  # a path we cannot write fails here, not mid-run
        # each signal's name and its value when a tick lacks it (NaN of its shape)
        self._layout = [(s.name, np.full(tuple(s.shape), np.nan)) for s in signals]
        if live:
            try:
                import foxglove  # noqa: F401 (the writer serves the live view)
            except ImportError as exc:
                raise ConfigError("the live view needs foxglove-sdk: pip install "
                                  "'handeye-hal[live]'", path="recording.live") from exc
        self._process = subprocess.Popen(
            [sys.executable, "-m", "handeye_hal.mcap_writer", str(path),
             *(["--live", live] if live else [])],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE if live else subprocess.DEVNULL,
            stderr=subprocess.PIPE, start_new_session=True,
            bufsize=0)  # records go straight to the pipe: a frame is not copied twice
        _widen(self._process.stdin)
        self.live_url = self._live_url() if live else ""
        """``ws://HOST:PORT`` of the live view, or empty."""
        self._error: str | None = None
        self._sequence = -1
        self._pose_names: tuple[str, ...] = ()
        self._closed = False
        header = {"chunk_size": chunk_size, "config": config,
                  "signals": [[s.name, list(s.shape), s.unit, s.description] for s in signals]}
        self._send(b"H", 0.0, json.dumps(header).encode())

    def _live_url(self) -> str:
        """The writer's first line: where its live server listens."""
        stdout = self._process.stdout
        assert stdout is not None
        line = stdout.readline().decode(errors="replace").strip()
        stdout.close()
        if not line.startswith("live ws://"):
            self._process.wait(timeout=10)
            assert self._process.stderr is not None
            tail = self._process.stderr.read()[-1000:].decode(errors="replace").strip()
            raise ConfigError(f"the live view could not start: "
                              f"{tail.splitlines()[-1] if tail else 'the writer exited'}",
                              path="recording.live")
        return line.removeprefix("live ")

    def _send(self, kind: bytes, t: float, *parts: bytes | memoryview) -> None:
        """One record; its payload given in parts, written without joining them."""
        stdin = self._process.stdin
        assert stdin is not None
        try:
            for part in (HEADER.pack(kind, t, sum(memoryview(p).nbytes for p in parts)),
                         *parts):
                view = memoryview(part)
                while view.nbytes:  # an unbuffered pipe may take part of a write
                    view = view[stdin.write(view) or 0:]
        except (BrokenPipeError, OSError) as exc:
            raise OSError(f"writing run.mcap failed: {self._failure()}") from exc

    def _failure(self) -> str:
        """The writer's last error line (read once, kept: a later call says the same)."""
        if self._error is None:
            self._process.wait(timeout=10)
            assert self._process.stderr is not None
            tail = self._process.stderr.read()[-2000:].decode(errors="replace").strip()
            self._error = tail.splitlines()[-1] if tail else \
                f"the writer exited {self._process.returncode}"
        return self._error

    def append(self, t: float, values: Mapping[str, Any], frame: Frame | None = None,
               poses: Mapping[str, FloatArray] | None = None) -> None:
        """One tick: its signals, the frame if it is new, the plant's poses."""
        flat = [np.ravel(np.asarray(values.get(name, missing), dtype="<f8"))
                for name, missing in self._layout]
        self._send(b"S", t, np.concatenate(flat).tobytes() if flat else b"")
        if frame is not None and frame.sequence != self._sequence:
            self._sequence = frame.sequence
            image = np.ascontiguousarray(frame.image, dtype=np.uint8)
            channels = image.shape[2] if image.ndim == 3 else 1
            self._send(b"F", frame.t, struct.pack("<III", image.shape[0], image.shape[1],
                                                  channels), memoryview(image.data).cast("B"))
        if poses:
            names = tuple(poses)
            if names != self._pose_names:
                self._pose_names = names
                self._send(b"N", t, json.dumps(list(names)).encode())
            self._send(b"P", t, np.array([poses[n] for n in names], dtype="<f8").tobytes())

    def record(self, tick: TickRecord) -> None:
        """A session's sink: the tick's signals, its frame and the plant's poses (from the
        ``poses`` callable given at construction)."""
        self.append(tick.t, tick.values, tick.observation.frame,
                    self._poses() if self._poses is not None else None)

    def add_can(self, frames: Iterable[tuple[float, int, bool, bytes]], period: float,
                lockstep: bool = True) -> int:
        """CAN frames (wall timestamp, id, extended, data) on the run's simulated time
        (:func:`can_sim_times`, ``period`` the control period [s]; through the SYNCs of a
        lock-step run, else the wall time since the first frame); returns how many."""
        frames = list(frames)
        syncs = [f[0] for f in frames if f[1] == 0x080 and not f[2]] if lockstep else []
        times = can_sim_times([f[0] for f in frames], syncs, period)
        rows = [[t, stamp, arbitration_id, extended, data.hex()]
                for t, (stamp, arbitration_id, extended, data) in zip(times, frames,
                                                                       strict=True)]
        if rows:
            self._send(b"C", 0.0, json.dumps(rows).encode())
        return len(rows)

    def finish(self, metadata: Mapping[str, Mapping[str, Any]]) -> None:
        """Write the metadata (e.g. ``metrics``, ``manifest``) and the summary; close."""
        if self._closed:
            return
        self._closed = True
        assert self._process.stdin is not None and self._process.stderr is not None
        try:
            if self._error is not None:  # the writer died earlier: say why, once more
                raise OSError(f"writing run.mcap failed: {self._error}")
            self._send(b"M", 0.0, json.dumps(metadata, default=float).encode())
            self._send(b"E", 0.0, b"")
            self._process.stdin.close()
            if self._process.wait(timeout=120) != 0:
                raise OSError(f"writing run.mcap failed: {self._failure()}")
        finally:
            if not self._process.stdin.closed:
                self._process.stdin.close()
            if self._process.poll() is None:
                self._process.wait(timeout=120)
            self._process.stderr.close()


def _widen(pipe: Any) -> None:
    """Make the pipe hold a few frames (Linux): a frame then goes in one write, and the
    loop does not wait on the writer's every read (measured: 0.8 ms a frame at 64 KiB)."""
    try:
        import fcntl

        size = int(Path("/proc/sys/fs/pipe-max-size").read_text())
        fcntl.fcntl(pipe.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), min(size, 4 << 20))
    except (ImportError, OSError, ValueError):
        pass  # another OS, or a smaller limit: slower, not wrong


def can_messages(path: Path) -> list[tuple[float, int, bool, bytes]]:
    """The frames of a bus trace python-can can read (``can.log``); none without python-can
    or the file.

    Raises
    ------
    ConfigError
        The file is no trace python-can reads.
    """
    if not path.is_file():
        return []
    try:
        import can
    except ImportError:
        return []
    try:
        with can.LogReader(str(path)) as reader:
            return [(float(m.timestamp), int(m.arbitration_id), bool(m.is_extended_id),
                     bytes(m.data)) for m in reader]
    except Exception as exc:  # python-can's readers raise what their parsers meet
        raise ConfigError(f"{str(path)!r} is no CAN trace python-can reads: "
                          f"{type(exc).__name__}: {exc}") from exc


def can_sim_times(stamps: list[float], syncs: list[float], period: float) -> list[float]:
    """The frames' wall stamps [s] on the run's simulated time [s].

    The k-th SYNC (k = 1, 2, ...) is sent when tick k − 1 advances the plant, at simulated
    time k·period; a frame between two SYNCs is placed by linear interpolation between
    them, one after the last SYNC at wall-clock rate from it. Without SYNCs (a trace of
    another kind), the wall time since the first frame. Start-up frames before the first
    SYNC are placed before it at wall-clock rate, and never before 0.
    """
    if not stamps:
        return []
    if not syncs:
        return [max(0.0, s - stamps[0]) for s in stamps]
    wall = np.asarray(syncs, dtype=float)
    sim = period * np.arange(1, len(syncs) + 1)
    values = np.interp(stamps, wall, sim)
    before, after = np.asarray(stamps) < wall[0], np.asarray(stamps) > wall[-1]
    values[before] = sim[0] + (np.asarray(stamps)[before] - wall[0])
    values[after] = sim[-1] + (np.asarray(stamps)[after] - wall[-1])
    return [float(v) for v in np.maximum(values, 0.0)]
