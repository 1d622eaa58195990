"""``run.log``: the text log of one run, from the loggers of the packages that run it.

The file takes INFO and above from the framework's own loggers and from those of the
plug-ins the run is built from (by their top-level package: a third party's
``my_controllers`` as much as ``handeye_plants``), for the duration of the run. It never
touches the root logger: an application that calls :func:`~handeye_hal.runner.run_scenario`
keeps its own logging as it configured it (the console handler is the CLI's business).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path

__all__ = ["FRAMEWORK_LOGGERS", "RunLogFile"]

FRAMEWORK_LOGGERS = ("handeye_hal", "handeye_plants", "handeye_drivers",
                     "handeye_controllers", "handeye_perception")
"""The loggers every run's log listens to."""


class RunLogFile:
    """``path`` receiving the records of ``loggers`` (and of those :meth:`attach` adds)
    until :meth:`close`; each logger passes INFO meanwhile (its level is restored after)."""

    def __init__(self, path: Path, loggers: Iterable[str] = FRAMEWORK_LOGGERS) -> None:
        self.handler = _QuietFileHandler(path, encoding="utf-8")
        self.handler.setFormatter(
            logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        self.handler.setLevel(logging.INFO)
        self._levels: dict[str, int] = {}
        self.attach(loggers)

    def attach(self, loggers: Iterable[str]) -> None:
        """Listen to ``loggers`` too (names of packages or modules)."""
        for name in loggers:
            if name in self._levels or any(name.startswith(f"{n}.") for n in self._levels):
                continue  # a parent already passes it on
            logger = logging.getLogger(name)
            self._levels[name] = logger.level
            if logger.getEffectiveLevel() > logging.INFO:
                logger.setLevel(logging.INFO)
            logger.addHandler(self.handler)

    @property
    def dropped(self) -> int:
        """Records that could not be written (a full disk)."""
        return getattr(self.handler, "dropped", 0)

    def close(self) -> None:
        """Detach from every logger, restore their levels, close the file; idempotent."""
        for name, level in self._levels.items():
            logger = logging.getLogger(name)
            logger.removeHandler(self.handler)
            logger.setLevel(level)
        self._levels = {}
        self.handler.close()


class _QuietFileHandler(logging.FileHandler):
    """A record that cannot be written (a full disk) is dropped, not printed with a
    traceback; the run's own error reaches the manifest and the console."""

    def handleError(self, record: logging.LogRecord) -> None:
        self.dropped = getattr(self, "dropped", 0) + 1
