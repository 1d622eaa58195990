"""Hardware-in-the-loop: the SoftArm PID scenario through the CANopen servo-valve units.

In lock-step mode with the same seed the run through CAN must reproduce the in-process
run (softarm-sine-pid.toml) exactly: the same 11-bit set-points, the same encoder
counts, one plant period per SYNC. Transports: ``virtual`` (in-process, always),
``udp_multicast`` between two processes inside a private network namespace (root only;
its multicast groups must never leave the machine), ``socketcan`` on vcan0 (where the
kernel has it).
"""

import math
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest

from handeye_drivers.can.unit import ServoValveUnits
from handeye_hal.recording import load_log
from handeye_hal.runner import plant_seed, run_scenario
from handeye_hal.scenario import load_scenario
from handeye_plants.softarm import SoftArmPlant

from ..conftest import SCENARIOS
from .namespace import SKIP_REASON, namespace_available, serve_and_run

pytestmark = pytest.mark.hil

DURATION = f"duration={2 * 2 * math.pi}"


def bus_overrides(interface, channel):
    return [f"drivers.{i}.{key}={value}" for i in (0, 1)
            for key, value in (("interface", f'"{interface}"'), ("channel", f'"{channel}"'))]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid.toml", [DURATION]), out,
                 progress=False)
    return load_log(out)


def assert_same_run(log, reference):
    assert len(log["t"]) == len(reference["t"])
    np.testing.assert_allclose(log["q"], reference["q"], atol=1e-12)  # rad
    np.testing.assert_allclose(log["p_cmd"], reference["p_cmd"], atol=1e-6)  # Pa


def test_virtual_bus_lockstep_reproduces_the_in_process_run(tmp_path, reference):
    plant = SoftArmPlant(joints=1)
    plant.reset(plant_seed(1))
    bus = can.Bus(interface="virtual", channel="hil-virtual")
    units = ServoValveUnits(plant, bus, lockstep=True, period=0.02)
    units.start()
    try:
        scenario = load_scenario(SCENARIOS / "softarm-sine-pid-can.toml",
                                 [DURATION, *bus_overrides("virtual", "hil-virtual")])
        result = run_scenario(scenario, tmp_path / "run", progress=False)  # plots on
        time.sleep(0.6)  # longer than the master timeout (0.5 s): a silent host would trip
        states = units.summary()["states"]
    finally:
        units.close()
        bus.shutdown()
        plant.close()
    assert result.status == "completed"
    assert states == {1: "disabled"}  # the protocol's end, not FAULT after the products
    assert_same_run(load_log(tmp_path / "run"), reference)
    trace = list(can.LogReader(str(tmp_path / "run" / "can.log")))
    assert sum(m.arbitration_id == 0x080 for m in trace) == result.ticks  # one SYNC a tick
    assert (tmp_path / "run" / "can-busload.json").exists()


@pytest.mark.skipif(not namespace_available(), reason=SKIP_REASON)
def test_udp_multicast_between_processes_in_a_private_namespace(tmp_path, reference):
    out = tmp_path / "run"
    overrides = " ".join(f"--set '{o}'" for o in
                         [DURATION, *bus_overrides("udp_multicast", "239.74.163.2")])
    _, server = serve_and_run(
        tmp_path, "--plant softarm --joints 1 --interface udp_multicast "
                  "--channel 239.74.163.2 --lockstep --seed 1",
        f"{sys.executable} -m handeye_hal.cli run {SCENARIOS}/softarm-sine-pid-can.toml "
        f"--out {out} --no-progress {overrides}")
    assert "stopped:" in server  # clean shutdown on SIGTERM
    assert_same_run(load_log(out), reference)


@pytest.mark.skipif(not Path("/sys/class/net/vcan0").exists(),
                    reason="no SocketCAN vcan0 here (this kernel has no vcan module); "
                           "scripts/setup-vcan.sh creates it where the kernel has one")
def test_socketcan_vcan0(tmp_path, reference):
    bus = can.Bus(interface="socketcan", channel="vcan0")
    plant = SoftArmPlant(joints=1)
    plant.reset(plant_seed(1))
    units = ServoValveUnits(plant, bus, lockstep=True, period=0.02)
    units.start()
    try:
        scenario = load_scenario(SCENARIOS / "softarm-sine-pid-can.toml",
                                 [DURATION, *bus_overrides("socketcan", "vcan0")])
        run_scenario(scenario, tmp_path / "run", progress=False)
    finally:
        units.close()
        bus.shutdown()
        plant.close()
    assert_same_run(load_log(tmp_path / "run"), reference)
