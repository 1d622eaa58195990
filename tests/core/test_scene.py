"""Scene capabilities: tasks reach their world only through declared protocols and
``truth()``, never through a concrete plant class."""

import ast
import importlib
import inspect

import pytest

from handeye_hal.errors import ConfigError
from handeye_hal.registry import default_registry
from handeye_hal.rig import build
from handeye_hal.scenario import parse_scenario
from handeye_hal.testing import FakeArmPlant, check_plant


def test_a_task_on_a_plant_without_its_capabilities_is_refused_at_build_time():
    scenario = parse_scenario({
        "name": "t", "duration": 0.2, "period": 0.04,
        "plant": {"name": "fake-arm", "joints": 3, "camera": True},
        "perception": {"object": {"name": "blob"}},
        "controller": {"name": "eye-in-hand"}, "task": {"name": "oscar-positioning"}})
    with pytest.raises(ConfigError) as error:
        build(scenario)
    message = str(error.value)
    assert "\n" not in message
    assert "oscar-positioning" in message and "FakeArmPlant" in message
    assert "place_object, place_hand, render_view" in message and "offers none" in message


class Pretends(FakeArmPlant):
    """Declares a capability it does not implement."""

    scene = frozenset({"place_object", "teleport"})


def test_the_plant_checker_catches_a_capability_declared_but_missing():
    report = check_plant(Pretends)
    problems = " ".join(report.problems)
    assert "unknown scene capabilities ['teleport']" in problems
    assert "declares 'place_object' but lacks a method of PlacesObject" in problems


def _task_modules():
    for name in default_registry.plugins("tasks"):
        module = importlib.import_module(default_registry.info("tasks", name).target
                                         .split(":")[0])
        yield name, module


@pytest.mark.parametrize(("name", "module"), list(_task_modules()),
                         ids=[n for n, _ in _task_modules()])
def test_no_task_imports_a_plant_class_or_tests_isinstance_against_one(name, module):
    tree = ast.parse(inspect.getsource(module))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            assert not (node.module.startswith("handeye_plants")
                        and node.module.endswith(".plant")), \
                f"{name} imports {node.module}"
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "isinstance":
            checked = ast.unparse(node.args[1])
            assert "Plant" not in checked, f"{name} tests isinstance against {checked}"
