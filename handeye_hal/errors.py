"""One exception hierarchy for the whole framework.

Every error says what happened, what was expected, what was received and how to fix it.
Third-party exceptions are wrapped with ``raise ... from exc`` so the cause stays visible.

>>> try:
...     raise ConfigError("must be > 0, got -1", path="run.period")
... except HandeyeError as exc:
...     print(exc)
run.period: must be > 0, got -1
"""

from __future__ import annotations

from typing import TypeVar

T = TypeVar("T")

__all__ = [
    "ConfigError",
    "UsageError",
    "DeviceError",
    "DeviceInitializationError",
    "DeviceOperationError",
    "DeviceStateError",
    "DeviceTimeoutError",
    "DuplicatePluginError",
    "HandeyeError",
    "present",
    "unobserved",
    "MissingDependencyError",
    "PluginLoadError",
    "PluginNotFoundError",
    "SafetyLimitError",
    "SimulationDivergedError",
]


class HandeyeError(Exception):
    """Root of every error raised by handeye-hal and its plug-ins.

    Catch this to handle any framework failure; the CLI turns it into a one-line message.
    """


class ConfigError(HandeyeError, ValueError):
    """A scenario, parameter or command-line value is wrong.

    Examples: malformed TOML; an unknown key; a string where a number was expected; a
    period of ``-1`` s; both ``amplitude`` and ``amplitude_deg`` given.

    Parameters
    ----------
    message : str
        What was wrong and what was expected.
    path : str, optional
        Dotted key path of the offending value (``"controller.kp"``), prefixed to the message.
    """

    def __init__(self, message: str, *, path: str | None = None) -> None:
        self.path = path
        self.detail = message
        super().__init__(f"{path}: {message}" if path else message)

    def at(self, prefix: str) -> ConfigError:
        """Return the same error with ``prefix`` prepended to its key path."""
        path = f"{prefix}.{self.path}" if self.path else prefix
        return type(self)(self.detail, path=path)


class PluginNotFoundError(HandeyeError, LookupError):
    """No plug-in of that name is registered in the group.

    Examples: ``controller = "pdi"`` (did you mean ``pid``?); a ``module:Class`` reference
    whose module or attribute does not exist.
    """


class DuplicatePluginError(HandeyeError):
    """Two installed distributions register the same plug-in name in one group.

    Fix by uninstalling one of them or renaming its entry point; names never silently override.
    """


class PluginLoadError(HandeyeError, ImportError):
    """A registered plug-in was found but importing it failed (a bug in the plug-in)."""


class MissingDependencyError(PluginLoadError):
    """A plug-in needs an optional dependency that is not installed.

    The message names the extra to install, e.g. ``pip install 'handeye-plants[softarm]'``.
    """


class DeviceError(HandeyeError):
    """Base of errors raised by devices (robots, cameras, valves) and their drivers."""


class DeviceInitializationError(DeviceError):
    """A device could not be configured or activated.

    Examples: the CAN node reports the wrong device profile; a bus channel does not exist;
    a camera plug-in got an image size it cannot render.
    """


class DeviceOperationError(DeviceError):
    """A device operation failed while the device was in use.

    Examples: a bus error while sending a PDO; a robot asked for a command mode it does not
    support; a camera returned an image of the wrong shape.
    """


class DeviceStateError(DeviceOperationError):
    """A device was used in the wrong lifecycle state.

    Examples: ``read_state()`` before ``activate()``; any call after ``close()``.
    """


class DeviceTimeoutError(DeviceError, TimeoutError):
    """A device did not answer in time.

    Examples: no TPDO within the SYNC timeout; an SDO upload that was never answered.
    """


class SafetyLimitError(HandeyeError, ValueError):
    """A command was outside the limits the device accepts; nothing was sent.

    Examples: a pressure set-point of NaN, below 0 Pa or above the supply pressure; a joint
    position set-point outside the joint range.
    """


class SimulationDivergedError(HandeyeError, ArithmeticError):
    """A simulated plant's state became non-finite or left its physical range.

    The run stops at once; everything recorded up to that point is kept.
    """


class UsageError(HandeyeError, RuntimeError):
    """An object was used out of its order (``step`` before ``reset``, a state asked for
    before it exists): a bug in the calling code, named in one line."""


def unobserved(what: str, device: str) -> UsageError:
    """The error of an observation without ``what`` (e.g. "joint state"), which the
    ``device`` (e.g. "robot") the controller requires gives."""
    return UsageError(f"the observation holds no {what}: the rig lacks the {device} this "
                      "controller requires")


def present(value: T | None, what: str) -> T:
    """``value``, or :class:`UsageError` naming ``what`` is missing and why.

    The runtime check of state that exists only after a call (a controller's learners
    after ``reset``); unlike ``assert`` it stays under ``python -O``.
    """
    if value is None:
        raise UsageError(what)
    return value
