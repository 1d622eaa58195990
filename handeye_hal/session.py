"""The tick of the loop, written once: :class:`Session` owns a built rig and runs it.

::

    direct    scenario events; task.direct(t)          (the only place the world is scripted)
    sense     robot.read_state(), camera.capture(), valves.read_pressures() (and each shadow's)
    perceive  perception(frame, attention)             -> Observation.features
    refer     task.reference(t)
    decide    the controller's step, an agent's action or a checker's probe
    act       robot.command(), valves.set_pressures(), gripper.set_active() (every rig's)
    judge     task.judge(observation, reference, command, truth)   (observes only)
    record    every sink gets the tick's record (CSV log, MCAP, ...)
    advance   plant.step(period) and lock-step drivers; a real-time clock then sleeps

Every front-end drives this one session: ``handeye run`` (:mod:`handeye_hal.runner`), the
Gymnasium environment, both conformance checkers and the tests. A front-end only chooses
who decides and which sinks listen. The Gymnasium environment needs the observation
before its agent decides, so the tick is also offered in its two halves,
:meth:`Session.begin` (direct to refer) and :meth:`Session.finish` (act to advance);
:meth:`Session.step` is the two with the decision between them.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from handeye_hal.clock import Clock
from handeye_hal.errors import DeviceOperationError, HandeyeError
from handeye_hal.events import Event
from handeye_hal.plant import DeviceSet
from handeye_hal.references import check_reference, field_values, named_fields
from handeye_hal.rig import Rig
from handeye_hal.rig import reset as reset_rig
from handeye_hal.shadows import shadow_values
from handeye_hal.signals import Signal, check_values
from handeye_hal.tick_signals import declared_signals, standard_values
from handeye_hal.types import Attention, Command, Observation, Reference

__all__ = ["Decide", "Session", "TickRecord", "TickSink", "apply_command"]

log = logging.getLogger(__name__)

Decide = Callable[[Observation, Reference], Command]
"""Who decides a tick: the observation and reference in, the command out."""


@dataclass(frozen=True)
class TickRecord:
    """What one tick saw, wanted, did and published.

    Attributes
    ----------
    index : int
        The tick's number in the episode, from 0.
    t : float
        Simulated time of the tick [s].
    observation, reference, command
        What was sensed and perceived, what the task wanted, what was sent.
    truth : mapping
        The plant's ground truth the task was shown (empty without a simulated plant).
    values : mapping of str to array
        The value of every declared signal (:attr:`Session.signals`) this tick, by name.
    """

    index: int
    t: float
    observation: Observation
    reference: Reference
    command: Command
    truth: Mapping[str, Any]
    values: Mapping[str, Any]


class TickSink(Protocol):
    """Something that listens to the ticks of a session (a log file, an MCAP file, a
    live stream). It is given every record in order, after the judge and before the plant
    advances; it must not change the record."""

    def record(self, tick: TickRecord) -> None: ...


@dataclass
class _Pending:
    """The first half of a tick, waiting for its decision."""

    started: float
    observation: Observation
    reference: Reference


class Session:
    """A built rig and the one tick every front-end runs on it.

    Parameters
    ----------
    rig : Rig
        Built and activated (:func:`handeye_hal.rig.build`); the session does not close it.
    period : float
        Control period [s].
    events : sequence of Event
        Scenario events, applied in the *direct* step when due.
    sinks : sequence of TickSink
        Given every tick's record.
    clock : Clock, optional
        Waited on at the end of every tick (a real-time clock paces the run); None: no wait.
    """

    def __init__(self, rig: Rig, period: float, *, events: Sequence[Event] = (),
                 sinks: Sequence[TickSink] = (), clock: Clock | None = None) -> None:
        self.rig, self.period = rig, period
        self.events = tuple(events)
        self.sinks = list(sinks)
        self.clock = clock
        self.signals: tuple[Signal, ...] = declared_signals(rig, bool(self.events))
        self.tick_times: list[float] = []
        """Each tick's wall time from its start to the clock's wait [s], this episode."""
        self._published = _published(rig)
        self._shadow_features = frozenset(
            s.name for s in self.signals if s.name.startswith("shadow.") and ".features." in s.name)
        self._fields = rig.task.reference_fields()
        self._index, self._applied = 0, 0
        self._attention: Mapping[str, Attention] = {}
        self._pending: _Pending | None = None

    @property
    def index(self) -> int:
        """The number of the next tick in this episode."""
        return self._index

    @property
    def t(self) -> float:
        """Simulated time of the next tick [s]."""
        return self._index * self.period

    @property
    def finished(self) -> bool:
        """The task is over."""
        return bool(self.rig.task.finished)

    def reset(self, seed: int) -> None:
        """Start a new episode as :func:`~handeye_hal.rig.build` would for scenario seed
        ``seed`` (plant, perception, controller and task from that seed's streams)."""
        reset_rig(self.rig, seed)
        self._fields = self.rig.task.reference_fields()
        self._index, self._applied = 0, 0
        self.tick_times.clear()
        self._attention = {}
        self._pending = None

    def step(self, decide: Decide | None = None) -> TickRecord:
        """Run one whole tick; ``decide`` replaces the rig's controller for it."""
        observation, reference = self.begin()
        command = (decide or self.rig.controller.step)(observation, reference)
        return self.finish(command)

    def begin(self) -> tuple[Observation, Reference]:
        """The first half of a tick: *direct*, *sense*, *perceive* and *refer*."""
        if self._pending is not None:
            raise HandeyeError("begin() twice: finish() the tick that was begun first")
        started = time.perf_counter()
        t = self.t
        self._direct(t)
        rig = self.rig
        observation = rig.devices.observe(t)
        features = rig.perception(observation.frame, self._attention)
        if features:
            observation = dataclasses.replace(observation, features=features)
        for shadow in rig.shadows:  # sensed and perceived as the primary is
            shadow.sense(t, self._attention)
        reference = rig.task.reference(t)
        check_reference(f"task {type(rig.task).__name__}", self._fields, reference)
        self._pending = _Pending(started, observation, reference)
        return observation, reference

    def finish(self, command: Command) -> TickRecord:
        """The second half: *act*, *judge*, *record* and *advance*; the tick's record."""
        pending = self._pending
        if pending is None:
            raise HandeyeError("finish() without begin(): a tick starts with begin()")
        self._pending = None
        if not isinstance(command, Command):
            raise HandeyeError(f"the decision of tick {self._index} is a "
                               f"{type(command).__name__}, not a Command")
        rig, t = self.rig, self.t
        observation, reference = pending.observation, pending.reference
        apply_command(rig.devices, command)
        for shadow in rig.shadows:  # every command to every rig (Simderella's broadcast)
            apply_command(shadow.devices, command)
        truth = rig.plant.truth() if rig.plant else {}
        rig.task.judge(observation, reference, command, truth)
        self._attention = command.attention
        record = TickRecord(self._index, t, observation, reference, command, truth,
                            self._values(t, observation, reference, command, truth))
        for sink in self.sinks:
            sink.record(record)
        for item in rig.steppables():
            item.step(self.period)
        self.tick_times.append(time.perf_counter() - pending.started)
        if self.clock is not None:
            self.clock.wait()
        self._index += 1
        return record

    def _direct(self, t: float) -> None:
        """The scenario events due by ``t`` [s], then ``task.direct(t)``."""
        events, rig = self.events, self.rig
        while self._applied < len(events) and events[self._applied].at <= t + 1e-9:
            if rig.plant is None:
                raise HandeyeError("scenario events need a simulated plant")
            for name, value in events[self._applied].changes.items():
                rig.plant.adjust(name, value)
                log.info("t = %.3f s: %s set to %g", t, name, value)
            self._applied += 1
        rig.task.direct(t)

    def _values(self, t: float, observation: Observation, reference: Reference,
                command: Command, truth: Mapping[str, Any]) -> dict[str, Any]:
        rig = self.rig
        values = standard_values(t, observation, reference, command, rig.description)
        if self.events:
            values["events"] = float(self._applied)
        values.update(field_values(reference, named_fields(self._fields)))
        for label, found in observation.features.items():
            values.update((f"features.{label}.{k}", v) for k, v in found.items())
        for prefix, owner, signals, source in self._published:
            given = truth if prefix == "truth" else source()
            checked = check_values(owner, signals, given)
            values.update((f"{prefix}.{k}", v) for k, v in checked.items())
        if rig.shadows:
            values.update(shadow_values(rig.shadows, observation,
                                        rig.plant.poses() if rig.plant else {},
                                        self._shadow_features))
        return values


def _published(rig: Rig) -> tuple[tuple[str, str, tuple[Signal, ...], Callable[[], Any]], ...]:
    """Who publishes ``ctrl.*``, ``task.*`` and ``truth.*``: declarations are fixed for a
    run, so they are read once."""
    plant = rig.plant
    return (("ctrl", f"controller {type(rig.controller).__name__}", rig.controller.signals(),
             rig.controller.diagnostics),
            ("task", f"task {type(rig.task).__name__}", rig.task.signals(),
             rig.task.diagnostics),
            ("truth", f"plant {type(plant).__name__}", plant.signals() if plant else (),
             plant.truth if plant else dict))


def apply_command(devices: DeviceSet, command: Command) -> None:
    """Send a command to the devices it addresses; a command for a device the rig does
    not have is refused (:class:`DeviceOperationError`), never dropped."""
    if command.joints is not None:
        if devices.robot is None:
            raise DeviceOperationError("the controller sent a joint command but the rig has "
                                       "no robot")
        devices.robot.command(command.joints)
    if command.pressures is not None:
        if devices.valves is None:
            raise DeviceOperationError("the controller sent pressures but the rig has no valves")
        devices.valves.set_pressures(command.pressures)
    if command.gripper_active is not None:
        if devices.gripper is None:
            raise DeviceOperationError("the controller switched a gripper the rig does not have")
        devices.gripper.set_active(command.gripper_active)
