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

# Drivers need the device they talk to; tests/drivers checks them against a live unit.
ALL_PLUGINS = [(kind, name) for kind in GROUPS if kind != "drivers"
               for name in default_registry.plugins(kind)]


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
