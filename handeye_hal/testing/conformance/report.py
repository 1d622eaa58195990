"""The outcome of a conformance check: each check's name and its problem (None if passed)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from handeye_hal.errors import DeviceStateError, HandeyeError

__all__ = ["ConformanceError", "Report", "require"]


class ConformanceError(HandeyeError, AssertionError):
    """A plug-in does not honour its interface; the message lists every failed check."""


@dataclass
class Report:
    """Outcome of a conformance check: each check's name and its problem (None if passed)."""

    subject: str
    results: list[tuple[str, str | None]] = field(default_factory=list)

    @property
    def problems(self) -> list[str]:
        return [f"{name}: {problem}" for name, problem in self.results if problem]

    @property
    def ok(self) -> bool:
        return not self.problems

    def extend(self, other: Report) -> None:
        self.results.extend((f"{other.subject}: {n}", p) for n, p in other.results)

    @contextlib.contextmanager
    def check(self, name: str) -> Iterator[None]:
        """Record the block as one check; any exception is its problem."""
        try:
            yield
        except Exception as exc:
            self.results.append((name, f"{type(exc).__name__}: {exc}"))
        else:
            self.results.append((name, None))

    def expect_raises(self, name: str, error: type[BaseException], action: Callable[[], Any]
                      ) -> None:
        try:
            action()
        except error:
            self.results.append((name, None))
        except Exception as exc:
            self.results.append((name, f"raised {type(exc).__name__} ({exc}), expected "
                                       f"{error.__name__}"))
        else:
            self.results.append((name, f"did not raise {error.__name__}"))

    def raise_for_problems(self) -> None:
        if self.problems:
            raise ConformanceError(f"{self.subject} fails {len(self.problems)} check(s):\n  "
                                   + "\n  ".join(self.problems))


def require(condition: bool, message: str) -> None:
    if not condition:
        raise ConformanceError(message)


def lifecycle_checks(report: Report, device: Any, use: Callable[[], Any]) -> None:
    """Checks common to all devices; leaves the device active."""
    if device.lifecycle_state.value != "active":
        report.expect_raises("use before activate raises DeviceStateError", DeviceStateError, use)
    with report.check("activate twice is harmless"):
        device.activate()
        device.activate()


def closing_checks(report: Report, device: Any, use: Callable[[], Any]) -> None:
    with report.check("close is idempotent"):
        device.close()
        device.close()
    report.expect_raises("use after close raises DeviceStateError", DeviceStateError, use)


