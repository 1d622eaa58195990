"""Every shipped scenario runs from its file, and `handeye metrics` scores it again alike.

Scenarios that take more than about half a minute run shortened (the `--set` overrides below);
the CAN scenarios need their servo-valve units and are run by tests/hil and
tests/core/test_shadows.py.
"""

import math

import pytest

from handeye_hal.rescore import rescore
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

from .conftest import SCENARIOS

SHORTENED = {
    "oscar-positioning": ["task.goals=40", "task.last=20"],
    "oscar-positioning-shadow": ["task.goals=10", "task.last=5"],
    "oscar-dh-positioning": ["task.goals=20", "task.last=10"],
    "ur5-positioning": ["task.goals=20", "task.last=10"],
    "oscar-camera-rotation": ["task.goals=40", "task.rotate_after=20", "task.last=10"],
    "train-learn-rt": ["duration=300.0"],
    "learn-reaction-time": ["duration=300.0"],
    "softarm-sine-network": ["duration=100.0"],
    "softarm-adaptation": ["duration=200.0"],  # the payload changes at 151 s
    "soft-manipulator-explore": ["task.samples=20"],
    "soft-point-to-point": ["duration=20.0"],
    "soft-infinity-scarce": ["duration=30.0"],
    "soft-infinity-broyden": ["duration=30.0"],
    "oscar-time-to-contact": ["task.trials=10", "task.last=5"],
    "oscar-time-to-contact-thesis": ["task.trials=10", "task.last=5"],
}
PRETRAINED = {"soft-point-to-point", "soft-fixation-push", "soft-infinity-scarce",
              "soft-infinity-broyden",
              "soft-infinity-load"}
"""Servo scenarios pre-trained on an exploration run: given the session's small one."""
NEEDS_UNITS = {"softarm-sine-pid-can", "softarm-sine-pid-shadow-can"}  # tests/core/test_shadows
SCENARIO_NAMES = sorted(p.stem for p in SCENARIOS.glob("*.toml") if p.stem not in NEEDS_UNITS)


def same(a, b):
    return a.keys() == b.keys() and all(
        (math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k] for k in a)


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_the_scenario_runs_and_rescores_to_the_same_metrics(name, tmp_path, request):
    overrides = list(SHORTENED.get(name, []))
    if name in PRETRAINED:
        overrides.append(f'controller.pretrain="{request.getfixturevalue("soft_exploration")}"')
    scenario = load_scenario(SCENARIOS / f"{name}.toml", overrides)
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    assert result.status == "completed"
    assert result.metrics, "no metrics"
    assert same(rescore(tmp_path / "run", write=False), result.metrics)
