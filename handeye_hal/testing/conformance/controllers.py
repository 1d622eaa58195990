"""Conformance check of a :class:`~handeye_hal.Controller`, in a closed loop on a fake rig.

The rig has the roles the controller ``requires``; a camera controller sees a white disc
off the image centre through the perceivers it names in its class attribute
``conformance["perception"]`` and must act on it. The class attribute ``conformance``
(a mapping) may also give ``joints`` (the fake arm's joint count), ``parameters``
(values for a quicker check, e.g. a smaller calibration grid) and ``reference`` (a value
for each named reference field the controller ``needs_reference``; the joint fields are a
slow sine).
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from handeye_hal.controller import Controller, LearnedState
from handeye_hal.errors import ConfigError
from handeye_hal.params import bind_parameters
from handeye_hal.perception import Perception
from handeye_hal.references import JOINT_SLOTS, joint_fields
from handeye_hal.registry import Registry, default_registry
from handeye_hal.rig import Rig, assemble, seed_streams
from handeye_hal.session import Session
from handeye_hal.signals import Signal
from handeye_hal.testing.conformance.report import Report, require
from handeye_hal.testing.fake_controllers import IdleController
from handeye_hal.testing.fakes import FakeArmPlant
from handeye_hal.testing.sessions import ReferenceTask
from handeye_hal.types import Command, Reference, RigDescription

__all__ = ["check_controller", "perception_for", "rig_for"]

CAMERA_OFFSET = (20.0, 12.0)
"""Where the fake camera shows its disc at zero joint angles [px from the centre]."""


def rig_for(requires: frozenset[str], joints: int = 3,
            sensed_features: bool = False) -> FakeArmPlant:
    """A fake plant offering the roles in ``requires``.

    Pressure-driven controllers get valves (two channels per joint, read-only encoders);
    others get a position/velocity-commanded arm whose set-points are reached quickly
    and exactly, and a camera seeing a disc off the image centre (with
    ``sensed_features``, also sensing its features on each frame).
    """
    return FakeArmPlant(joints=joints, valves="valves" in requires,
                        camera="camera" in requires, gripper="gripper" in requires,
                        time_constant=0.05, camera_offset=CAMERA_OFFSET,
                        camera_features=sensed_features)


def perception_for(spec: Mapping[str, Mapping[str, Any]],
                   registry: Registry | None = None) -> Perception:
    """The perceive stage of a conformance spec: label -> table with ``name``."""
    registry = registry or default_registry
    perceivers = {}
    for label, table in spec.items():
        factory = registry.load("perceivers", str(table["name"]))
        values = {k: v for k, v in table.items() if k != "name"}
        perceivers[label] = factory(**bind_parameters(factory, values,
                                                      path=f"perception.{label}"))
    return Perception(perceivers)


@dataclass
class _Run:
    commands: list[np.ndarray]
    diagnostics: list[dict[str, np.ndarray]]
    acted: int
    drew: bool


def _flat(command: Command) -> np.ndarray:
    parts = [command.joints.values if command.joints is not None else np.zeros(0),
             command.pressures if command.pressures is not None else np.zeros(0),
             np.array([float(command.gripper_active)]) if command.gripper_active is not None
             else np.zeros(0)]
    parts += [a.centre for a in command.attention.values()]
    return np.concatenate(parts)


def _closed_loop(factory: Callable[..., Controller], params: dict[str, Any],
                 spec: Mapping[str, Any], seed: int, ticks: int, period: float,
                 keep: list[Controller] | None = None) -> _Run:
    """Run the controller on a fresh fake rig; ``keep`` receives it (else it is closed)."""
    requires: frozenset[str] = getattr(factory, "requires", frozenset())
    plant = rig_for(requires, int(spec.get("joints", 3)))
    rig: Rig | None = None
    try:
        rig = assemble(plant, plant.devices, perception_for(spec.get("perception", {})),
                       period, lambda description: factory(description, **params),
                       lambda: _Probe(getattr(factory, "needs_reference", {}),
                                      spec.get("reference", {})), seed)
        rng = rig.rngs["controller"]
        untouched = np.random.default_rng(seed_streams(seed)["controller"])
        session = Session(rig, period)
        run = _Run([], [], 0, False)
        for _ in range(ticks):
            record = session.step()
            command = record.command
            run.acted += command.joints is not None or command.pressures is not None
            run.commands.append(_flat(command))
            run.diagnostics.append({k[len("ctrl."):]: v for k, v in record.values.items()
                                    if k.startswith("ctrl.")})
        run.drew = json.dumps(rng.bit_generator.state, sort_keys=True) != \
            json.dumps(untouched.bit_generator.state, sort_keys=True)
        if keep is not None:
            keep.append(rig.controller)
            rig.controller = IdleController(rig.description)  # the caller closes it
        return run
    finally:
        if rig is not None:
            rig.close()
        else:
            plant.close()


class _Probe(ReferenceTask):
    """The checker's task: a slow sine on every joint (``q``, ``dq``, ``ddq``) and, for
    each other field the controller needs, the value the spec's ``reference`` gives."""

    def __init__(self, needs: Mapping[str, str | None], given: Mapping[str, Any]) -> None:
        super().__init__(self._sine, ())
        missing = sorted(set(needs) - set(JOINT_SLOTS) - set(given))
        if missing:
            raise ConfigError(f"the controller needs the reference fields {missing}: give "
                              "their values in its conformance['reference']")
        self._given = {name: np.asarray(given[name], dtype=float) for name in needs
                       if name not in JOINT_SLOTS}
        self._units = {name: needs[name] or "1" for name in self._given}

    def reference_fields(self) -> tuple[Signal, ...]:
        named = tuple(Signal(name, self._units[name], "the checker's constant value",
                             value.shape) for name, value in self._given.items())
        return joint_fields(self.rig) + named

    def _sine(self, t: float) -> Reference:
        n = self.rig.n_joints
        q = 0.3 * np.sin(t) * np.ones(n)
        return Reference(t=t, q=q, dq=0.3 * np.cos(t) * np.ones(n), ddq=-q,
                         fields=self._given)


def _same(a: _Run, b: _Run) -> bool:
    if len(a.commands) != len(b.commands):
        return False
    same_commands = all(np.array_equal(x, y, equal_nan=True)
                        for x, y in zip(a.commands, b.commands, strict=True))
    return same_commands and all(
        all(np.array_equal(x[k], y[k], equal_nan=True) for k in x)
        for x, y in zip(a.diagnostics, b.diagnostics, strict=True))


def check_controller(factory: Callable[..., Controller], params: dict[str, Any] | None = None,
                     *, ticks: int = 300, period: float = 0.02) -> Report:
    """Check a :class:`Controller` class in a closed loop with a fake plant.

    Commands must be :class:`Command` objects whose values the fake devices accept; the
    controller must act (at least three joint or pressure commands); its diagnostics must
    match its declared signals every tick, and the signal families it publishes be declared
    as the families have them; the same seed must give identical commands and
    another seed different ones when it draws random numbers; a learned state must load
    back as it was saved; a rig lacking a required role must be refused.
    """
    spec: Mapping[str, Any] = getattr(factory, "conformance", {})
    params = {**(params or {}), **dict(spec.get("parameters", {}))}
    params = bind_parameters(factory, params, path=getattr(factory, "__name__", "controller"))
    requires: frozenset[str] = getattr(factory, "requires", frozenset())
    report = Report(f"controller {getattr(factory, '__name__', factory)!s}")
    if requires:
        bare = RigDescription(control_period=period)
        report.expect_raises("a rig without the required devices is refused", ConfigError,
                             lambda: factory(bare, **params))
    runs: dict[str, _Run] = {}
    kept: list[Controller] = []
    with report.check(f"{ticks} closed-loop ticks give valid commands and declared signals"):
        runs["first"] = _closed_loop(factory, params, spec, 1, ticks, period, kept)
    if "first" not in runs:
        return report
    with report.check("acts: at least 3 joint or pressure commands"):
        require(runs["first"].acted >= 3, f"only {runs['first'].acted} commands in {ticks} "
                "ticks with a visible target")
    with report.check("same seed, same commands and signals"):
        require(_same(runs["first"], _closed_loop(factory, params, spec, 1, ticks, period)),
                "two runs with seed 1 differ")
    with report.check("another seed, other commands (if it draws random numbers)"):
        other = _closed_loop(factory, params, spec, 2, ticks, period)
        if runs["first"].drew:
            require(not _same(runs["first"], other), "draws random numbers, but seeds 1 "
                    "and 2 gave the same run: the rng of reset() does not reach them")
        else:
            require(_same(runs["first"], other), "draws no random numbers, yet seeds 1 "
                    "and 2 gave different runs")
    controller = kept[0]
    try:
        for family in controller.publishes:
            with report.check(f"declares the {family.name} signals it publishes"):
                family.check(type(controller).__name__, controller.signals())
        if isinstance(controller, LearnedState):
            with report.check("a saved learned state loads back as it was"):
                _learned_round_trip(factory, params, spec, controller, period)
    finally:
        with report.check("close is idempotent"):
            controller.close()
            controller.close()
    return report


def _learned_round_trip(factory: Callable[..., Controller], params: dict[str, Any],
                        spec: Mapping[str, Any], controller: LearnedState,
                        period: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        first, second = Path(tmp) / "first", Path(tmp) / "second"
        controller.save_learned(first)
        fresh: list[Controller] = []
        _closed_loop(factory, params, spec, 5, 1, period, fresh)
        loaded = fresh[0]
        try:
            assert isinstance(loaded, LearnedState)
            loaded.load_learned(first)
            loaded.save_learned(second)
        finally:
            loaded.close()
        for name in ("state.json",):
            require(json.loads((first / name).read_text()) ==
                    json.loads((second / name).read_text()), f"{name} differs after loading")
        with np.load(first / "state.npz") as a, np.load(second / "state.npz") as b:
            require(sorted(a.files) == sorted(b.files), "saved arrays differ after loading")
            for key in a.files:
                require(np.array_equal(a[key], b[key], equal_nan=True),
                        f"array {key!r} differs after loading")
