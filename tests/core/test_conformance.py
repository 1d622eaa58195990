"""The conformance checkers pass on every registered plug-in and catch broken ones."""

import numpy as np
import pytest

from handeye_hal.registry import GROUPS, default_registry
from handeye_hal.testing import (
    ConformanceError,
    FakeArmPlant,
    check_controller,
    check_plant,
    check_plugin,
    check_valve,
)
from handeye_hal.testing.fakes import FakeValve

# Drivers need the device they talk to; tests/drivers checks them against a live unit. The
# remote plant needs a rig server: tests/core/test_remote_rig.py checks it serving three.
ALL_PLUGINS = [(kind, name) for kind in GROUPS if kind != "drivers"
               for name in default_registry.plugins(kind)
               if (kind, name) != ("plants", "remote")]


@pytest.mark.parametrize(("kind", "name"), ALL_PLUGINS, ids=[f"{k}:{n}" for k, n in ALL_PLUGINS])
def test_every_registered_plugin_conforms(kind, name):
    check_plugin(kind, name).raise_for_problems()


def test_fake_plant_variants_conform():
    for options in ({"valves": True}, {"camera": True, "gripper": True}, {"noise": 0.01}):
        check_plant(lambda o=options: FakeArmPlant(**o)).raise_for_problems()


class LaxValve(FakeValve):
    """Broken on purpose: skips the range check of the base class."""

    def set_pressures(self, pressures):
        self._write_pressures(np.asarray(pressures, dtype=float))


def test_checker_catches_a_valve_that_accepts_bad_setpoints():
    plant = FakeArmPlant(valves=True)
    valve = LaxValve(plant._state, supply=5e5)
    report = check_valve(valve)
    assert not report.ok
    assert any("NaN set-point refused" in p for p in report.problems)
    with pytest.raises(ConformanceError, match="fails"):
        report.raise_for_problems()
    plant.close()


def test_checker_catches_a_nondeterministic_plant():
    class Noisy(FakeArmPlant):
        def step(self, dt):
            super().step(dt)
            self._state.q += np.random.default_rng().normal(size=self._state.q.size)

    report = check_plant(Noisy)
    assert any("identical states" in p for p in report.problems)


def test_checker_catches_a_controller_with_wrong_shapes():
    from handeye_hal.controller import Controller
    from handeye_hal.types import Command

    class Wrong(Controller):
        requires = frozenset({"valves"})

        def reset(self, rng):
            pass

        def step(self, observation, reference):
            return Command(pressures=np.zeros(self.rig.n_channels + 1))

    report = check_controller(Wrong)
    assert any("valid commands" in p for p in report.problems)


def test_checker_catches_a_gripper_command_the_runner_refuses():
    """The checker drives the runner's own tick: a gripper switched on a rig without a
    gripper is refused there too (it was skipped silently)."""
    from handeye_hal.controller import Controller
    from handeye_hal.types import Command, CommandMode, JointCommand

    class Gripping(Controller):
        requires = frozenset({"robot"})

        def reset(self, rng):
            pass

        def step(self, observation, reference):
            return Command(joints=JointCommand(CommandMode.POSITION, reference.q),
                           gripper_active=True)

    report = check_controller(Gripping)
    assert any("gripper the rig does not have" in p for p in report.problems), \
        report.problems


def test_checker_catches_a_decision_that_is_not_a_command():
    from handeye_hal.controller import Controller

    class Sloppy(Controller):
        requires = frozenset({"robot"})

        def reset(self, rng):
            pass

        def step(self, observation, reference):
            return reference.q

    report = check_controller(Sloppy)
    assert any("is a ndarray, not a Command" in p for p in report.problems), report.problems


ORDER: list[str] = []


def _ordered_task():
    from handeye_hal.tasks.trajectory import JointTrajectoryTask

    class Ordered(JointTrajectoryTask):
        """Notes the order of its calls in ORDER."""

        def direct(self, t):
            ORDER.append("direct")
            super().direct(t)

        def reference(self, t):
            ORDER.append("reference")
            return super().reference(t)

        def judge(self, *args):
            ORDER.append("judge")
            super().judge(*args)

        def diagnostics(self):
            ORDER.append("diagnostics")
            return super().diagnostics()

    Ordered.__module__, Ordered.__qualname__ = __name__, "Ordered"
    return Ordered


Ordered = _ordered_task()


def test_the_task_checker_asks_for_the_reference_after_sensing(monkeypatch):
    """The runner's order: direct, sense, refer, decide, act, judge, diagnostics."""
    from handeye_hal.testing import check_task

    order = ORDER
    order.clear()
    from handeye_hal.testing.fakes import FakeRobot

    read = FakeRobot.read_state

    def sensed(self):
        order.append("sense")
        return read(self)

    monkeypatch.setattr(FakeRobot, "read_state", sensed)
    check_task(Ordered).raise_for_problems()
    ticks, tick = [], []
    for step in order:
        if step == "direct" and tick:
            ticks.append(tick)
            tick = []
        tick.append(step)
    assert len(ticks) > 50  # the run and the checker's own sessions
    for steps in ticks:
        if "reference" in steps:
            assert "sense" in steps[:steps.index("reference")], steps
        if "diagnostics" in steps:
            assert "judge" in steps[:steps.index("diagnostics")], steps


def spied(cls, *interfaces):
    """A subclass of ``cls`` that records which of the interfaces' public methods run."""
    calls = set()

    def wrap(name):
        original = getattr(cls, name)

        def method(self, *args, **kwargs):
            calls.add(name)
            return original(self, *args, **kwargs)

        return method

    names = [n for interface in interfaces for n, v in vars(interface).items()
             if callable(v) and not n.startswith("_") and not isinstance(v, type)]
    spy = type(f"Spied{cls.__name__}", (cls,), {n: wrap(n) for n in names})
    spy.__module__ = __name__
    spy.calls, spy.interface_methods = calls, set(names)
    return spy


def _spies():
    from handeye_controllers.local_network import LocalNetworkController
    from handeye_hal.controller import Controller, LearnedState
    from handeye_hal.perception import Perceiver
    from handeye_hal.plant import Plant
    from handeye_hal.task import Task
    from handeye_perception.blob import BlobPerceiver
    from handeye_plants.oscar.task import PositioningTask

    return {"plant": spied(FakeArmPlant, Plant),
            "controller": spied(LocalNetworkController, Controller, LearnedState),
            "task": spied(PositioningTask, Task), "perceiver": spied(BlobPerceiver, Perceiver)}


SPIES = _spies()
for _spy in SPIES.values():
    globals()[_spy.__name__] = _spy  # importable as tests.core.test_conformance:<name>


def test_the_checkers_call_every_interface_method():
    from handeye_hal.testing import check_perceiver, check_task

    spy = SPIES["plant"]
    check_plant(lambda: spy(camera=True, gripper=True)).raise_for_problems()
    assert spy.interface_methods - spy.calls == set()
    spy = SPIES["controller"]
    check_controller(spy).raise_for_problems()
    assert spy.interface_methods - spy.calls == set()
    spy = SPIES["task"]
    check_task(spy).raise_for_problems()
    assert spy.interface_methods - spy.calls == set()
    spy = SPIES["perceiver"]
    check_perceiver(spy).raise_for_problems()
    assert spy.interface_methods - spy.calls == set()
