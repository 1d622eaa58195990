"""Each sweep worker's run process: ``python -m handeye_hal.sweep.run_process``.

A Dask worker process has threads of its own (its event loop, heartbeats, the nanny's
pipe), and every one of them takes the interpreter lock when it wakes. A scenario run
calls back into Python at every simulation step, so in a worker it ran 25-40 % slower
than in a plain process (docs/experiments.md, "Sweeps on Dask"). The worker therefore
hands its points to a process of its own that has one thread and stays up between
points (its imports stay warm, as in a plain loop of runs); the worker's thread only
waits on a pipe, without the interpreter lock.

Protocol: one JSON object per line on standard input, ``{"scenario", "overrides",
"seed", "directory", "config_hash"}``; one JSON row per line back on the original
standard output (a run's own prints go to standard error). When standard input closes,
also when the worker dies mid-run, the process exits at once, so a retried point never
shares its directory with a run that is still going.
"""

from __future__ import annotations

import atexit
import json
import os
import queue
import signal
import subprocess
import sys
import threading
from typing import IO, Any

__all__ = ["PointRunner", "main", "stop_points"]

_runners: list[PointRunner] = []
_stopped: set[str] = set()  # the ids of interrupted sweeps


class PointRunner:
    """The parent's handle on one run process, started on first use and again after it
    died."""

    def __init__(self) -> None:
        self._process: subprocess.Popen[bytes] | None = None
        self.current: str | None = None
        """The id of the sweep whose point runs now."""
        _runners.append(self)
        atexit.register(self.close)

    @property
    def pid(self) -> int | None:
        """The run process's id, or None before the first point and after it died."""
        return None if self._process is None else self._process.pid

    def run(self, request: dict[str, Any]) -> dict[str, Any]:
        """Run one point in the run process; its row (status, metrics, wall time, error)."""
        sweep = request.get("sweep", "")
        if sweep in _stopped:
            return {"status": "not run", "metrics": {}, "error": "the sweep was interrupted"}
        self.current = sweep
        try:
            return self._run(request)
        finally:
            self.current = None

    def _run(self, request: dict[str, Any]) -> dict[str, Any]:
        process = self._process
        if process is None or process.poll() is not None:
            process = self._process = subprocess.Popen(
                [sys.executable, "-m", "handeye_hal.sweep.run_process"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        assert process.stdin is not None and process.stdout is not None
        try:
            process.stdin.write(json.dumps(request).encode() + b"\n")
            process.stdin.flush()
            line = process.stdout.readline()
        except BrokenPipeError:
            line = b""
        if not line:  # the run process died (a crash in a plug-in's native code, say)
            self.close()
            code = process.returncode
            cause = f"signal {-code}" if code < 0 else f"exit code {code}"
            return {"status": "failed", "metrics": {},
                    "error": f"the point's run process ended with {cause} mid-run"}
        row: dict[str, Any] = json.loads(line)
        return row

    def close(self) -> None:
        """Stop the run process (it exits when its input closes)."""
        process, self._process = self._process, None
        if process is None:
            return
        for stream in (process.stdin, process.stdout):
            if stream is not None:
                stream.close()
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def stop_points(sweep: str) -> int:
    """Ctrl-C for the points of the sweep ``sweep`` (its id) in this worker process: a
    running one stops after its current tick and records itself as interrupted, one not
    yet started does not start. Returns how many were running."""
    _stopped.add(sweep)
    signalled = 0
    for runner in list(_runners):
        pid, current = runner.pid, runner.current
        if pid is not None and current == sweep:
            try:
                os.kill(pid, signal.SIGINT)
                signalled += 1
            except ProcessLookupError:
                pass
    return signalled


def _read_requests(source: IO[bytes], requests: queue.Queue[dict[str, Any]]) -> None:
    """Queue each request; exit the process when the input closes (the parent is gone)."""
    for line in source:
        requests.put(json.loads(line))
    os._exit(0)  # also mid-run: a dead worker's point is retried elsewhere


def main() -> int:
    from handeye_hal.sweep.engine import execute_point

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the sweep stops us by closing our input
    replies = os.fdopen(os.dup(sys.stdout.fileno()), "w")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # a run's prints must not reach replies
    requests: queue.Queue[dict[str, Any]] = queue.Queue()
    threading.Thread(target=_read_requests, args=(sys.stdin.buffer, requests),
                     daemon=True).start()
    while True:
        r = requests.get()
        row = execute_point(r["scenario"], r["overrides"], r["seed"], r["directory"],
                            r["config_hash"])
        replies.write(json.dumps(row, default=float) + "\n")
        replies.flush()


if __name__ == "__main__":
    sys.exit(main())
