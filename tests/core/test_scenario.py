import math

import pytest

from handeye_hal.errors import ConfigError
from handeye_hal.scenario import apply_overrides, load_scenario

GOOD = """
name = "t"
duration = 1.0
period_ms = 20
[plant]
name = "fake-arm"
joints = 2
[controller]
name = "joint-p"
[task]
name = "joint-trajectory"
amplitude_deg = 10
"""


def test_good_scenario_is_resolved_to_si(scenario_file):
    scenario = load_scenario(scenario_file(GOOD))
    assert scenario.period == pytest.approx(0.02)
    assert scenario.task.params["amplitude"] == pytest.approx(math.radians(10))
    assert scenario.plant.params["time_constant"] == 0.2  # default filled in
    assert scenario.n_ticks == 50
    with pytest.raises(TypeError):
        scenario.plant.params["joints"] = 3  # frozen


def test_malformed_toml_names_line_and_column(scenario_file):
    with pytest.raises(ConfigError, match=r"line 3, column \d+"):
        load_scenario(scenario_file('name = "x"\nduration = 1\nperiod = = 2\n'))


def test_unknown_plugin_suggests(scenario_file):
    with pytest.raises(ConfigError, match=r"controller\.name: .*did you mean 'joint-p'"):
        load_scenario(scenario_file(GOOD.replace('"joint-p"', '"joint-q"')))


def test_unknown_key_names_its_path(scenario_file):
    with pytest.raises(ConfigError, match=r"plant\.jionts: unknown key; did you mean 'joints'"):
        load_scenario(scenario_file(GOOD.replace("joints = 2", "jionts = 2")))


def test_wrong_type_names_its_path(scenario_file):
    with pytest.raises(ConfigError, match=r"plant\.joints: expected an integer, got string"):
        load_scenario(scenario_file(GOOD.replace("joints = 2", 'joints = "two"')))


def test_out_of_range_values(scenario_file):
    with pytest.raises(ConfigError, match=r"scenario\.period: must be > 0"):
        load_scenario(scenario_file(GOOD.replace("period_ms = 20", "period_ms = -20")))
    with pytest.raises(ConfigError, match=r"plant\.joints: must be >= 1"):
        from handeye_hal.runner import build

        build(load_scenario(scenario_file(GOOD.replace("joints = 2", "joints = 0"))))


def test_value_given_twice(scenario_file):
    with pytest.raises(ConfigError, match="given twice"):
        load_scenario(scenario_file(GOOD.replace("amplitude_deg = 10",
                                                 "amplitude_deg = 10\namplitude = 0.1")))


def test_missing_sections(scenario_file):
    with pytest.raises(ConfigError, match=r"missing \[task\]"):
        load_scenario(scenario_file(GOOD.split("[task]")[0]))


def test_overrides_and_seed(scenario_file):
    scenario = load_scenario(scenario_file(GOOD), ["plant.joints=3", "task.joint=2"], seed=9)
    assert scenario.plant.params["joints"] == 3
    assert scenario.seed == 9
    assert apply_overrides({}, ["a.b=hello world"]) == {"a": {"b": "hello world"}}
    with pytest.raises(ConfigError, match=r"dotted\.key=value"):
        apply_overrides({}, ["nonsense"])
