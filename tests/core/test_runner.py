import json
import math

import numpy as np
import pandas as pd
import pytest

from handeye_hal.clock import RealTimeClock
from handeye_hal.errors import ConfigError, SimulationDivergedError
from handeye_hal.recording import load_log
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario
from handeye_hal.testing import fake_controllers, fakes

from ..conftest import SCENARIOS

EXPECTED_FILES = {"config.toml", "manifest.json", "log.csv", "log.columns.json",
                  "metrics.json", "run.log"}


def test_quickstart_writes_every_output(tmp_path):
    result = run_scenario(load_scenario(SCENARIOS / "quickstart.toml"), tmp_path / "run",
                          progress=False)
    run = tmp_path / "run"
    assert result.status == "completed"
    assert {p.name for p in run.iterdir()} >= EXPECTED_FILES
    assert {"joints.png", "tracking.png", "theta_vs_theta_d.png"} <= {
        p.name for p in (run / "plots").iterdir()}
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["seed"] == 1
    assert manifest["packages"]["handeye-hal"]
    assert manifest["sim_time"] == pytest.approx(result.sim_time)
    frame = pd.read_csv(run / "log.csv")  # one call with pandas
    assert len(frame) == result.ticks
    metrics = json.loads((run / "metrics.json").read_text())
    assert 0 < metrics["rms_error_deg"] < 3.0  # the P controller tracks the sine
    # The resolved config runs again and reproduces the run exactly.
    again = run_scenario(load_scenario(run / "config.toml"), tmp_path / "again", progress=False)
    assert again.metrics == result.metrics


def test_same_seed_same_log_other_seed_differs(tmp_path):
    scenario = load_scenario(SCENARIOS / "quickstart.toml", ["duration=1.0"])
    run_scenario(scenario, tmp_path / "a", progress=False)
    run_scenario(scenario, tmp_path / "b", progress=False)
    other = load_scenario(SCENARIOS / "quickstart.toml", ["duration=1.0"], seed=2)
    run_scenario(other, tmp_path / "c", progress=False)
    a, b, c = (load_log(tmp_path / x) for x in "abc")
    np.testing.assert_array_equal(a["q"], b["q"])
    assert not np.array_equal(a["q"], c["q"])


def test_interrupted_run_keeps_what_was_recorded(tmp_path, monkeypatch):
    calls = {"n": 0}
    original = fake_controllers.ProportionalJointController.step

    def interrupting(self, observation, reference):
        calls["n"] += 1
        if calls["n"] == 40:
            raise KeyboardInterrupt
        return original(self, observation, reference)

    monkeypatch.setattr(fake_controllers.ProportionalJointController, "step", interrupting)
    result = run_scenario(load_scenario(SCENARIOS / "quickstart.toml"), tmp_path / "run",
                          progress=False)
    assert result.status == "interrupted" and result.ticks == 39
    assert len(load_log(tmp_path / "run")["t"]) == 39
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"


def test_diverging_plant_fails_and_keeps_log(tmp_path, monkeypatch):
    original = fakes.FakeArmPlant.step

    def diverging(self, dt):
        original(self, dt)
        if self.time > 0.5:
            self._state.q[:] = math.nan
            raise SimulationDivergedError("fake divergence for the test")

    monkeypatch.setattr(fakes.FakeArmPlant, "step", diverging)
    with pytest.raises(SimulationDivergedError):
        run_scenario(load_scenario(SCENARIOS / "quickstart.toml"), tmp_path / "run",
                     progress=False)
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert manifest["status"] == "failed"
    assert "fake divergence" in manifest["error"]
    assert "fake divergence" in (tmp_path / "run" / "run.log").read_text()
    assert len(load_log(tmp_path / "run")["t"]) > 20


def test_existing_run_directory_is_not_overwritten(tmp_path):
    scenario = load_scenario(SCENARIOS / "quickstart.toml", ["duration=0.2"])
    run_scenario(scenario, tmp_path / "run", progress=False)
    with pytest.raises(ConfigError, match="already holds a run"):
        run_scenario(scenario, tmp_path / "run", progress=False)


def test_controller_requirements_are_checked(tmp_path, scenario_file):
    path = scenario_file("""
name = "t"
duration = 1.0
period = 0.02
[plant]
name = "fake-arm"
valves = true
[controller]
name = "joint-p"
[task]
name = "joint-trajectory"
""")
    with pytest.raises(ConfigError, match="accepts no joint commands"):
        run_scenario(load_scenario(path), tmp_path / "run", progress=False)


def test_realtime_run_is_paced_and_counts_overruns(tmp_path):
    scenario = load_scenario(SCENARIOS / "quickstart.toml", ["duration=0.3"])
    result = run_scenario(scenario, tmp_path / "run", realtime=True, progress=False)
    assert result.wall_time >= 0.28  # paced: not faster than real time
    clock = RealTimeClock(0.001)
    clock.start()
    import time

    time.sleep(0.005)
    clock.wait()
    assert clock.overruns == 1


def _chatty_task():
    """A task of a third party's package that logs (its logger: tests.core.test_runner)."""
    import logging as logging_

    from handeye_hal.tasks.trajectory import JointTrajectoryTask

    class ChattyTask(JointTrajectoryTask):
        def direct(self, t):
            if t == 0.0:
                logging_.getLogger(__name__).info("the third party speaks")
            super().direct(t)

    ChattyTask.__module__, ChattyTask.__qualname__ = __name__, "ChattyTask"
    return ChattyTask


ChattyTask = _chatty_task()


def test_run_log_takes_the_plugins_loggers_and_leaves_the_root_logger_alone(tmp_path):
    import logging as logging_

    from handeye_hal.scenario import parse_scenario

    root_handlers = list(logging_.getLogger().handlers)
    scenario = parse_scenario({
        "name": "t", "duration": 0.1, "period": 0.02, "plant": {"name": "fake-arm"},
        "controller": {"name": "joint-p"}, "task": {"name": f"{__name__}:ChattyTask"}})
    seen = []

    class Spy(logging_.Handler):
        def emit(self, record):
            seen.append(list(logging_.getLogger().handlers))

    spy = Spy()
    logging_.getLogger(__name__).addHandler(spy)
    try:
        run_scenario(scenario, tmp_path / "run", progress=False)
    finally:
        logging_.getLogger(__name__).removeHandler(spy)
    assert seen and seen[0] == root_handlers  # nothing added to the root logger mid-run
    assert logging_.getLogger().handlers == root_handlers
    assert "the third party speaks" in (tmp_path / "run" / "run.log").read_text()
