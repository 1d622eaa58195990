"""Signal families: controller signals a task judges, agreed in the core.

Most of what a controller publishes (``Controller.signals``) is its own business. Some of it
a task scores: the tracking task (seed 002) judges the target estimates and predictions of
whatever controller tracks the target. A :class:`SignalFamily` names those signals once,
with their units and shapes, so any controller can publish them and any task can judge
them without knowing the other: the controller lists the family in
``Controller.publishes``, the task names it in ``Task.judges``, and the rig is refused at
build time when the controller does not publish what the task judges (one line naming
both), or when a controller's declarations differ from the family's.

Members are ``required`` (every publisher declares them) or ``optional`` (a publisher may
leave them out; a task scores them only where the log has them, e.g. a calibration check).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from handeye_hal.errors import ConfigError
from handeye_hal.signals import Signal

__all__ = ["FAMILIES", "SignalFamily", "TARGET_TRACKING", "check_family"]

XY = ("x", "y")


@dataclass(frozen=True)
class SignalFamily:
    """Signals under agreed names, units and shapes (``ctrl.<name>`` in the log)."""

    name: str
    meaning: str
    required: tuple[Signal, ...]
    optional: tuple[Signal, ...] = ()

    @property
    def members(self) -> tuple[Signal, ...]:
        return self.required + self.optional

    def log_names(self) -> frozenset[str]:
        """The family's columns in the log (what a task judging it reads)."""
        return frozenset(f"ctrl.{s.name}" for s in self.members)

    def check(self, publisher: str, declared: Iterable[Signal]) -> None:
        """Refuse declarations that lack a required member or give a member another unit,
        shape or value names than the family.

        Raises
        ------
        ConfigError
        """
        mine = {s.name: s for s in declared}
        missing = [s.name for s in self.required if s.name not in mine]
        if missing:
            raise ConfigError(f"{publisher} says it publishes the {self.name} signals but "
                              f"declares no {', '.join(missing)}; declare them in signals()")
        for member in self.members:
            signal = mine.get(member.name)
            if signal is None:
                continue
            if (signal.unit, signal.shape, signal.labels) != (
                    member.unit, member.shape, member.labels):
                raise ConfigError(
                    f"{publisher} declares {member.name!r} as [{signal.unit}] of shape "
                    f"{signal.shape}; the {self.name} family has it as [{member.unit}] of "
                    f"shape {member.shape}{_components(member)}")


def _components(signal: Signal) -> str:
    return f" ({', '.join(signal.labels)})" if signal.labels else ""


def check_family(task: str, family: SignalFamily | None, controller: str,
                 publishes: Iterable[SignalFamily], declared: Iterable[Signal]) -> None:
    """At build time: the controller publishes the family the task judges, as declared.

    Raises
    ------
    ConfigError
    """
    if family is None:
        return
    offered = list(publishes)
    if family not in offered:
        names = ", ".join(f.name for f in offered) or "none"
        raise ConfigError(f"task {task} judges the {family.name} signals ({family.meaning}), "
                          f"but controller {controller} does not publish them (it publishes: "
                          f"{names}); choose a controller that does")
    family.check(f"controller {controller}", declared)


TARGET_TRACKING = SignalFamily(
    "target-tracking",
    "where a tracking controller believes a moving target is and will be",
    required=(
        Signal("tracking", "1", "1 while the controller pursues the target"),
        Signal("estimate", "m", "the target's position estimated from the newest frame "
               "(the filter the controller steers by)", (2,), XY),
        Signal("prediction", "m", "the target's position predicted over the reaction time",
               (2,), XY),
        Signal("reaction_time", "s", "the prediction horizon in use"),
    ),
    optional=(
        Signal("reaching", "1", "1 during reaching trials from away from the target (left "
               "out of the tracking error)"),
        Signal("velocity_scale", "1", "the pursuit's velocity scale λ in use"),
        Signal("validating", "1", "1 when a hand-eye validation point was measured at this "
               "tick"),
        Signal("lamp_map", "m", "the hand's position mapped from its image at that point",
               (2,), XY),
        Signal("lamp_linear", "m", "the same through a single affine map", (2,), XY),
        Signal("cv_est", "m", "baseline: a constant-velocity filter's estimate", (2,), XY),
        Signal("cv_pred", "m", "baseline: its prediction over the reaction time", (2,), XY),
        Signal("raw_est", "m", "baseline: the unfiltered measurement", (2,), XY),
        Signal("raw_pred", "m", "baseline: its prediction over the reaction time", (2,), XY),
        Signal("rt_pass", "1", "1 while the newest frame counts in a reaction-time pass"),
        Signal("rt_end", "1", "1 when a reaction-time search ended at this tick"),
        Signal("rt_scale", "1", "the λ that search is for (NaN: none)"),
        Signal("rt_learned", "s", "the reaction time it found (NaN at other ticks)"),
        Signal("trial_end", "1", "1 when a λ reaching trial ended at this tick"),
        Signal("trial_scale", "1", "λ of that trial (NaN at other ticks)"),
        Signal("grasp_time", "s", "its grasping time (NaN: missed, or other ticks)"),
    ))
"""Seed 002's tracking estimates, judged by the ``train-tracking`` task."""

FAMILIES: dict[str, SignalFamily] = {family.name: family for family in (TARGET_TRACKING,)}
"""The core's signal families by name."""
