"""One controller, several rigs: shadows get every command, scene change and step; the
primary's run is untouched by them; their divergence is logged, scored and plotted."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from handeye_hal.errors import ConfigError
from handeye_hal.recording import load_log
from handeye_hal.runner import plant_seed, run_scenario
from handeye_hal.scenario import load_scenario

from ..conftest import REPO, SCENARIOS

SHORT = ["duration=8.0", "task.goals=6", "task.last=3"]


def test_an_ideal_oscar_beside_one_with_joint_errors(tmp_path):
    shadowed = run_scenario(load_scenario(SCENARIOS / "oscar-positioning-shadow.toml", SHORT),
                            tmp_path / "shadowed", progress=False)
    alone = run_scenario(load_scenario(SCENARIOS / "oscar-positioning-shadow.toml",
                                       [*SHORT, "shadows=[]"]), tmp_path / "alone",
                         progress=False)
    a, b = load_log(shadowed.directory), load_log(alone.directory)
    assert [n for n in a if not n.startswith("shadow.")] == list(b)
    for name in b:  # the shadow changes nothing of the primary's run
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert {k: v for k, v in shadowed.metrics.items() if not k.startswith("shadow_")} \
        == alone.metrics
    m = shadowed.metrics
    # the primary's joint errors (up to 0.25°, 0.5° on joint 5) and where they take the tool
    assert 0 < m["shadow_ideal_pose_tool_rms"] < m["shadow_ideal_pose_tool_max"] < 0.03
    assert m["shadow_ideal_q_max"] > np.radians(0.05)
    assert "shadow_ideal_features_object_centre_rms" in m  # the blob, seen by each camera
    # every placement reached the shadow too: each goal starts both arms at one pose
    q = a["shadow.ideal.q"]
    assert np.min(np.max(np.abs(q), axis=1)) == 0.0
    assert (shadowed.directory / "plots" / "shadows.png").exists()
    rescored = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "metrics",
                               str(shadowed.directory), "--dry-run"], capture_output=True,
                              text=True, cwd=REPO, check=True)
    again = json.loads(rescored.stdout[rescored.stdout.index("{"):])
    assert again == pytest.approx(m, nan_ok=True)


def test_a_softarm_behind_can_units_shadows_the_in_process_one_exactly(tmp_path):
    can = pytest.importorskip("can", reason="the drivers' python-can is not installed")
    from handeye_drivers.can.unit import ServoValveUnits
    from handeye_plants.softarm import SoftArmPlant

    plant = SoftArmPlant(joints=1)
    plant.reset(plant_seed(1))
    bus = can.Bus(interface="virtual", channel="shadow-can")
    units = ServoValveUnits(plant, bus, lockstep=True, period=0.02)
    units.start()
    try:
        scenario = load_scenario(SCENARIOS / "softarm-sine-pid-shadow-can.toml", [
            "duration=4.0", *(f'shadows.0.drivers.{i}.channel="shadow-can"' for i in (0, 1))])
        result = run_scenario(scenario, tmp_path / "run", progress=False)
    finally:
        units.close()
        bus.shutdown()
        plant.close()
    assert result.status == "completed"
    log = load_log(result.directory)
    assert np.all(log["shadow.can.q"] == 0.0)  # lock-step through CAN: the same run
    # the pressures' 11-bit counts come back as Pa through another product: 3e-11 Pa
    assert np.max(np.abs(log["shadow.can.p"])) < 1e-6
    assert result.metrics["shadow_can_q_max"] == 0.0


@pytest.mark.parametrize("shadows, message", [
    ('[{name = "x"}]', "a shadow needs a plant or drivers"),
    ('[{name = "a b", plant = {name = "oscar"}}]', "expected a label"),
    ('[{name = "x", plant = {name = "oscar"}}, {name = "x", plant = {name = "oscar"}}]',
     "two shadows are named 'x'"),
    ('[{name = "x", plant = {name = "oscar"}, speed = 2}]', "unknown key 'speed'"),
    ('{name = "x"}', r"expected an array of tables \(\[\[shadows\]\]\)"),
    ('[{name = "x", plant = {name = "oscar", positioning_error = 1.0}}]',
     r"shadows\[0\]\.plant\.positioning_error"),
])
def test_a_bad_shadow_is_refused_naming_it(shadows, message, tmp_path):
    with pytest.raises(ConfigError, match=message):
        scenario = load_scenario(SCENARIOS / "oscar-positioning-shadow.toml",
                                 [f"shadows={shadows}", *SHORT])
        run_scenario(scenario, tmp_path / "run", progress=False)


def test_a_shadow_without_the_primarys_devices_is_refused_naming_it(tmp_path):
    with pytest.raises(ConfigError, match=r"shadows\[0\]: shadow 'arm' has no valves and "
                                          r"the primary rig does"):
        run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid.toml", [
            "duration=1.0", 'shadows = [{ name = "arm", plant = { name = "oscar" } }]']),
            tmp_path / "run", progress=False)
