"""The one lifecycle every device follows: configure, activate, deactivate, close.

::

    UNCONFIGURED --configure--> CONFIGURED --activate--> ACTIVE
                                    ^                      |
                                    +------deactivate------+
    any state --close--> CLOSED   (idempotent)

``with device:`` configures and activates on entry and closes on exit. A device that is
garbage-collected while still open emits a :class:`ResourceWarning`.
"""

from __future__ import annotations

import enum
import warnings
from types import TracebackType
from typing import TypeVar

from handeye_hal.errors import DeviceStateError

__all__ = ["Lifecycle", "LifecycleState"]

_L = TypeVar("_L", bound="Lifecycle")


class LifecycleState(enum.Enum):
    UNCONFIGURED = "unconfigured"
    CONFIGURED = "configured"
    ACTIVE = "active"
    CLOSED = "closed"


class Lifecycle:
    """Mixin implementing the lifecycle; subclasses override the ``_on_*`` hooks.

    Parameters
    ----------
    name : str
        Device name used in messages, e.g. ``"softarm.valves"``.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self._lifecycle = LifecycleState.UNCONFIGURED

    @property
    def lifecycle_state(self) -> LifecycleState:
        return self._lifecycle

    @property
    def closed(self) -> bool:
        return self._lifecycle is LifecycleState.CLOSED

    def configure(self) -> None:
        """Apply the configuration; allowed while not active."""
        self._refuse_if(LifecycleState.CLOSED, LifecycleState.ACTIVE, action="configure")
        self._on_configure()
        self._lifecycle = LifecycleState.CONFIGURED

    def activate(self) -> None:
        """Start operating; configures first when that was not done."""
        self._refuse_if(LifecycleState.CLOSED, action="activate")
        if self._lifecycle is LifecycleState.ACTIVE:
            return
        if self._lifecycle is LifecycleState.UNCONFIGURED:
            self.configure()
        self._on_activate()
        self._lifecycle = LifecycleState.ACTIVE

    def deactivate(self) -> None:
        """Stop operating but keep the configuration; a no-op unless active."""
        if self._lifecycle is LifecycleState.ACTIVE:
            self._on_deactivate()
            self._lifecycle = LifecycleState.CONFIGURED

    def close(self) -> None:
        """Release every resource; safe to call any number of times."""
        if self._lifecycle is LifecycleState.CLOSED:
            return
        try:
            self.deactivate()
        finally:
            self._lifecycle = LifecycleState.CLOSED
            self._on_close()

    def require_active(self, operation: str) -> None:
        """Raise :class:`DeviceStateError` unless the device is active."""
        if self._lifecycle is not LifecycleState.ACTIVE:
            raise DeviceStateError(
                f"cannot {operation}: {self.name!r} is {self._lifecycle.value}, expected active; "
                "call activate() first or use the device as a context manager"
            )

    def _refuse_if(self, *states: LifecycleState, action: str) -> None:
        if self._lifecycle in states:
            raise DeviceStateError(
                f"cannot {action} {self.name!r}: it is {self._lifecycle.value}"
                + ("; create a new device" if self.closed else "; deactivate() it first")
            )

    # Hooks: override what the device needs.
    def _on_configure(self) -> None:
        """Apply the configuration (called by :meth:`configure`)."""

    def _on_activate(self) -> None:
        """Start operating (called by :meth:`activate`)."""

    def _on_deactivate(self) -> None:
        """Stop operating (called by :meth:`deactivate`)."""

    def _on_close(self) -> None:
        """Release resources (called once by :meth:`close`)."""

    def __enter__(self: _L) -> _L:
        self.activate()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:
        if getattr(self, "_lifecycle", LifecycleState.CLOSED) is not LifecycleState.CLOSED:
            warnings.warn(
                f"{type(self).__name__} {getattr(self, 'name', '?')!r} was not closed; "
                "call close() or use it as a context manager",
                ResourceWarning,
                stacklevel=2,
            )
