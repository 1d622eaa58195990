"""Short versions of the SoftArm experiments, run end to end through the runner."""

import math

from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

from ..conftest import SCENARIOS


def test_sine_under_pid_lags_and_keeps_hysteresis(tmp_path):
    scenario = load_scenario(SCENARIOS / "softarm-sine-pid.toml",
                             [f"duration={3 * 2 * math.pi}"])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    m = result.metrics
    assert result.status == "completed"
    assert 3.0 < m["max_error_deg"] < 20.0
    assert m["lag_s"] > 0.1
    assert m["hysteresis_area_deg2"] > 50.0
    assert (tmp_path / "run" / "plots" / "theta_vs_theta_d.png").exists()


def test_hysteresis_programme_short(tmp_path):
    scenario = load_scenario(SCENARIOS / "softarm-hysteresis.toml", [
        "task.slow_period=20.0", "task.fast_period=2.0", "task.cycles=1", "task.hold=40.0",
        "task.settle=5.0"])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    m = result.metrics
    assert result.ticks * scenario.period < 70  # the task ended the run
    assert 0 < m["loop_width_deg_slow"] < m["loop_width_deg_fast"]
    assert m["creep_deg_200s"] > 0.1  # the key keeps its name; here it spans 35 s
    assert (tmp_path / "run" / "plots" / "theta_vs_dp.png").exists()
    assert (tmp_path / "run" / "plots" / "creep.png").exists()
