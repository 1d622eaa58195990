"""Stopping a run by signal without losing its record.

Ctrl-C (SIGINT) raises ``KeyboardInterrupt``; SIGTERM, SIGHUP (a closed terminal or ssh
session) and SIGQUIT (Ctrl-\\) raise :class:`Terminated`, which names the signal. Inside
the loop (:func:`between_ticks`) the first waits for the end of the current tick, so a signal
does not land inside a simulator's C++ step (where exudyn would turn it into a
``SystemError``); a second one raises at once (as the first signal's kind), so a tick that
blocks cannot hold the run. Elsewhere they raise at once. The run then writes everything
it has. While it does (metrics, plots, the learned state, the manifest), a further Ctrl-C or
SIGTERM only asks it to hurry: the optional parts are skipped, the manifest is still
written.
A run killed with SIGKILL keeps its manifest at ``"running"``; ``handeye check-run``
tells that it was killed.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import threading
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any

__all__ = ["STOP_SIGNALS", "Terminated", "between_ticks", "shielded", "stop_signal",
           "terminate_raises"]

log = logging.getLogger(__name__)


STOP_SIGNALS: tuple[int, ...] = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP", "SIGQUIT") if hasattr(signal, name))
"""The signals that stop a run as :class:`Terminated` (those this platform has)."""


class Terminated(BaseException):
    """The process got SIGTERM, SIGHUP or SIGQUIT (``signum``); like KeyboardInterrupt,
    not an error of the run."""

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


Handler = Callable[[int, "FrameType | None"], None]


@contextlib.contextmanager
def _handling(signals: tuple[int, ...], handler: Handler) -> Iterator[None]:
    """Within the block ``handler`` takes ``signals`` (in the main thread: elsewhere
    Python cannot install handlers, and the block runs unchanged); restored after."""
    if not _main_thread():
        yield
        return
    previous: dict[int, Any] = {s: signal.signal(s, handler) for s in signals}
    try:
        yield
    finally:
        for number, old in previous.items():
            signal.signal(number, old)


@contextlib.contextmanager
def terminate_raises() -> Iterator[None]:
    """Within the block, SIGTERM, SIGHUP and SIGQUIT raise :class:`Terminated` (in the
    main thread)."""

    def handler(signum: int, frame: FrameType | None) -> None:
        raise Terminated(signum)

    with _handling(STOP_SIGNALS, handler):
        yield


class PendingStop:
    """The first stop signal received inside :func:`between_ticks`, raised by :meth:`check`."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def check(self) -> None:
        """Raise ``KeyboardInterrupt`` (SIGINT) or :class:`Terminated` (the others) if one
        came."""
        if self.signum == signal.SIGINT:
            raise KeyboardInterrupt
        if self.signum is not None:
            raise Terminated(self.signum)


@contextlib.contextmanager
def between_ticks() -> Iterator[PendingStop]:
    """Within the block SIGINT and the stop signals are held until the caller's next
    ``check()``."""
    pending = PendingStop()

    def handler(signum: int, frame: FrameType | None) -> None:
        if pending.signum is None:
            pending.signum = signum
            log.warning("stopping after this tick (send the signal again to stop at once)")
        else:  # a second one: a tick that blocks must not hold the run
            pending.check()

    with _handling((signal.SIGINT, *STOP_SIGNALS), handler):
        yield pending


def stop_signal(exc: BaseException) -> BaseException | None:
    """The ``KeyboardInterrupt``/:class:`Terminated` behind ``exc``, if a signal caused it.

    A signal that lands while C++ code runs a Python callback (exudyn's user functions)
    surfaces as ``SystemError`` whose ``__cause__`` is the signal's exception.
    """
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:  # (a chain may loop)
        if isinstance(exc, (KeyboardInterrupt, Terminated)):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__  # type: ignore[assignment]
    return None


@contextlib.contextmanager
def shielded() -> Iterator[threading.Event]:
    """Within the block SIGINT and the stop signals set the yielded event instead of
    raising."""
    hurry = threading.Event()

    def handler(signum: int, frame: FrameType | None) -> None:
        hurry.set()

    with _handling((signal.SIGINT, *STOP_SIGNALS), handler):
        yield hurry
