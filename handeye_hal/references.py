"""Typed references: a task declares the fields of what it wants, a controller the fields
it reads, and the two are matched when the rig is built.

A task's :meth:`~handeye_hal.task.Task.reference_fields` are :class:`Signal` declarations
(name, unit, shape, meaning; for enumerations the names of their levels). The names
``q``, ``dq`` and ``ddq`` are the joint-space slots of :class:`Reference` (shape
(n_joints,)); any other name is an entry of ``Reference.fields``. A controller lists what
its ``step`` reads in ``needs_reference`` (name -> unit, or None for any unit, as for a
joint vector of mixed units). The session checks every reference against the declaration
(:func:`check_reference`) and logs the named fields as ``ref.<name>``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.signals import Signal, SignalError
from handeye_hal.types import Reference, RigDescription

__all__ = ["JOINT_SLOTS", "check_needs", "check_reference", "field_values", "joint_fields",
           "named_fields", "pressure_field"]

JOINT_SLOTS = ("q", "dq", "ddq")
"""Declared names that are :class:`Reference` attributes, not entries of its fields."""


def joint_fields(rig: RigDescription, unit: str = "rad", order: int = 2) -> tuple[Signal, ...]:
    """Declarations of a joint-space reference: ``q`` and, up to ``order``, ``dq``,
    ``ddq`` (n_joints,) in ``unit``, ``unit/s``, ``unit/s^2``."""
    n, names = (rig.n_joints,), rig.joint_names
    out = [Signal("q", unit, "wanted joint positions", n, names),
           Signal("dq", f"{unit}/s", "wanted joint velocities", n, names),
           Signal("ddq", f"{unit}/s^2", "wanted joint accelerations", n, names)]
    return tuple(out[:order + 1])


def pressure_field(rig: RigDescription, description: str = "pressure set-points"
                   ) -> Signal:
    """Declaration of a pressure programme ``pressures`` (n_channels,) [Pa]."""
    return Signal("pressures", "Pa", description, (rig.n_channels,), rig.valve_channels)


def named_fields(declared: Iterable[Signal]) -> tuple[Signal, ...]:
    """The declared fields that live in ``Reference.fields`` (all but the joint slots)."""
    return tuple(s for s in declared if s.name not in JOINT_SLOTS)


def check_needs(controller: str, needs: Mapping[str, str | None], task: str,
                declared: Iterable[Signal]) -> None:
    """Refuse a controller whose ``needs`` (name -> unit) the task's declared fields do not
    offer, in one line naming both.

    Raises
    ------
    ConfigError
    """
    offered = {s.name: s for s in declared}
    have = ", ".join(f"{s.name} [{s.unit}]" for s in offered.values()) or "no fields"
    for name, unit in needs.items():
        signal = offered.get(name)
        if signal is None:
            wanted = f" [{unit}]" if unit else ""
            raise ConfigError(f"controller {controller} reads the reference field "
                              f"{name!r}{wanted}, but task {task} offers {have}; choose a "
                              "task that gives it")
        if unit is not None and signal.unit != unit:
            raise ConfigError(f"controller {controller} reads the reference field {name!r} "
                              f"in {unit}, but task {task} gives it in {signal.unit}")


def check_reference(owner: str, declared: tuple[Signal, ...], reference: Reference) -> None:
    """One tick's reference against its declaration: every declared field given with its
    shape, nothing undeclared.

    Raises
    ------
    SignalError
        Naming the task (``owner``) and the field.
    """
    names = {s.name for s in declared}
    extra = sorted(set(reference.fields) - names) + \
        [n for n in JOINT_SLOTS if getattr(reference, n) is not None and n not in names]
    if extra:
        raise SignalError(f"{owner} gave undeclared reference fields {extra}; declare them "
                          f"in reference_fields() (declared: {', '.join(names) or 'none'})")
    for signal in declared:
        value = getattr(reference, signal.name) if signal.name in JOINT_SLOTS \
            else reference.fields.get(signal.name)
        if value is None:
            raise SignalError(f"{owner} did not give its declared reference field "
                              f"{signal.name!r} this tick (give NaN when there is no value)")
        if value.shape != signal.shape:
            raise SignalError(f"{owner} gave the reference field {signal.name!r} with shape "
                              f"{value.shape}, declared {signal.shape}")


def field_values(reference: Reference, declared: Iterable[Signal]) -> dict[str, FloatArray]:
    """The named fields' values as ``ref.<name>`` (for the log)."""
    return {f"ref.{s.name}": np.asarray(reference.fields[s.name]) for s in declared}
