"""Typed references: tasks declare their fields, controllers the fields they read, and the
two are matched when the rig is built; the fields are checked every tick and logged."""

import json
from types import MappingProxyType

import numpy as np
import pytest

from handeye_controllers.open_loop import OpenLoopPressureController
from handeye_hal.errors import ConfigError
from handeye_hal.recording import load_log
from handeye_hal.rig import build
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import parse_scenario
from handeye_hal.signals import Signal, SignalError
from handeye_hal.testing import ProportionalJointController
from handeye_hal.testing.sessions import ReferenceTask
from handeye_hal.types import Reference


class WantsGoal(ProportionalJointController):
    """Reads a field the joint-trajectory task does not offer."""

    needs_reference = MappingProxyType({"q": None, "goal_area": "px^2"})


class WantsMetres(OpenLoopPressureController):
    """Reads the pressure programme in the wrong unit."""

    needs_reference = MappingProxyType({"pressures": "m"})


class Sloppy(ReferenceTask):
    """Gives a field it never declared."""

    def __init__(self):
        super().__init__(lambda t: Reference(t=t, q=np.zeros(2), dq=np.zeros(2),
                                             fields={"extra": 1.0}), ("q", "dq"))


def scenario(controller, task, **plant):
    return parse_scenario({
        "name": "t", "duration": 0.2, "period": 0.02,
        "plant": {"name": "fake-arm", "joints": 2, **plant},
        "controller": {"name": controller}, "task": {"name": task}})


def test_a_controller_reading_a_field_the_task_lacks_is_refused_at_build_time():
    with pytest.raises(ConfigError) as error:
        build(scenario("tests.core.test_references:WantsGoal", "joint-trajectory"))
    message = str(error.value)
    assert "\n" not in message
    assert "WantsGoal" in message and "JointTrajectoryTask" in message
    assert "'goal_area' [px^2]" in message and "q [rad]" in message


def test_a_field_in_another_unit_is_refused_at_build_time():
    with pytest.raises(ConfigError, match=r"'pressures' in m, but task "
                                          r"PressureHysteresisTask gives it in Pa"):
        build(scenario("tests.core.test_references:WantsMetres", "pressure-hysteresis",
                       valves=True))


def test_an_undeclared_field_fails_the_tick_that_gives_it(tmp_path):
    with pytest.raises(SignalError, match=r"undeclared reference fields \['extra'\]"):
        run_scenario(scenario("joint-p", "tests.core.test_references:Sloppy"), tmp_path / "r",
                     progress=False)
    manifest = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert manifest["status"] == "failed"


def test_named_fields_are_logged_with_their_declaration(tmp_path):
    run_scenario(parse_scenario({
        "name": "t", "duration": 0.4, "period": 0.02,
        "plant": {"name": "fake-arm", "joints": 1, "valves": True},
        "controller": {"name": "open-loop"}, "task": {"name": "pressure-hysteresis"}}),
        tmp_path / "r", progress=False)
    log = load_log(tmp_path / "r")
    declared = log.signal("ref.pressures")
    assert declared.unit == "Pa" and declared.shape == (2,)
    np.testing.assert_array_equal(log["ref.pressures"], log["p_cmd"])  # sent unchanged


def test_the_gymnasium_spaces_come_from_the_declarations():
    from handeye_hal.gym.env import HandeyeEnv

    env = HandeyeEnv({"name": "t", "duration": 0.2, "period": 0.02,
                      "plant": {"name": "fake-arm", "joints": 1, "valves": True},
                      "controller": {"name": "open-loop"},
                      "task": {"name": "pressure-hysteresis"}})
    try:
        assert env.observation_space["reference/pressures"].shape == (2,)
        fields = env.rig.task.reference_fields()
        assert [f.name for f in fields] == ["pressures"]
        observation, _ = env.reset(seed=1)
        reference = env.rig.task.reference(0.0)
        np.testing.assert_allclose(observation["reference/pressures"],
                                   reference["pressures"].astype(np.float32))
    finally:
        env.close()


def test_a_missing_field_says_which_fields_there_are():
    reference = Reference(t=0.0, fields={"goal_area": 4.0})
    assert float(reference["goal_area"]) == 4.0 and "goal_area" in reference
    with pytest.raises(KeyError, match=r"no field 'goal'.*has: goal_area"):
        reference["goal"]
    assert not reference["goal_area"].flags.writeable


def test_declared_fields_must_be_given_every_tick_with_their_shape():
    from handeye_hal.references import check_reference

    declared = (Signal("goal", "px", "goal", (2,)),)
    check_reference("task T", declared, Reference(t=0.0, fields={"goal": (1.0, 2.0)}))
    with pytest.raises(SignalError, match="did not give its declared reference field 'goal'"):
        check_reference("task T", declared, Reference(t=0.0))
    with pytest.raises(SignalError, match=r"'goal' with shape \(3,\), declared \(2,\)"):
        check_reference("task T", declared, Reference(t=0.0, fields={"goal": (1, 2, 3)}))
