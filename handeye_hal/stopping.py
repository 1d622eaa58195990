"""Stopping a run by signal without losing its record.

Ctrl-C (SIGINT) raises ``KeyboardInterrupt`` and SIGTERM raises :class:`Terminated`, both
at the end of the current step of the loop; the run then writes everything it has. While
it does (metrics, plots, the learned state, the manifest), a further Ctrl-C or SIGTERM
only asks it to hurry: the optional parts are skipped, the manifest is still written.
A run killed with SIGKILL keeps its manifest at ``"running"``; ``handeye check-run``
tells that it was killed.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any

__all__ = ["Terminated", "shielded", "terminate_raises"]


class Terminated(BaseException):
    """The process got SIGTERM; like KeyboardInterrupt, not an error of the run."""


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def terminate_raises() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` (in the main thread)."""
    if not _main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        raise Terminated

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def shielded() -> Iterator[threading.Event]:
    """Within the block SIGINT and SIGTERM set the yielded event instead of raising."""
    hurry = threading.Event()
    if not _main_thread():
        yield hurry
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        hurry.set()

    previous: dict[int, Any] = {s: signal.signal(s, handler)
                                for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield hurry
    finally:
        for number, old in previous.items():
            signal.signal(number, old)
