"""The virtual servo-valve unit and the host drivers, on an in-process virtual bus."""

import struct
import subprocess
import sys
import time

import can
import canopen
import numpy as np
import pytest

from handeye_drivers.can import objects as od
from handeye_drivers.can.busload import bus_load, frame_bits
from handeye_drivers.can.host import CanEncoderDriver, CanValveDriver
from handeye_drivers.can.unit import ServoValveUnits
from handeye_hal.errors import DeviceInitializationError, DeviceTimeoutError, SafetyLimitError
from handeye_hal.testing import check_driver
from handeye_plants.softarm import SoftArmPlant


def drivers(channel, **options):
    valve = CanValveDriver(interface="virtual", channel=channel, joint_names=("j2",),
                           **options)
    encoder = CanEncoderDriver(interface="virtual", channel=channel, joint_names=("j2",))
    return valve, encoder


def wait_until(condition, timeout=3.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return False


def test_the_eds_loads_with_canopen_and_names_the_profile():
    dictionary = od.load_od(1)
    assert dictionary[0x1000].default & 0xFFFF == 408
    assert dictionary[0x6380][1].name == "Set-point agonist"
    assert dictionary[0x6004].name == "Position value"
    printed = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "valve", "eds"],
                             capture_output=True, text=True, check=True).stdout
    assert "[6380sub1]" in printed and "DataType=0x0003" in printed


def test_drivers_conform_and_drive_the_plant(unit):
    _units, channel = unit
    valve, encoder = drivers(channel)
    report = check_driver(valve)  # closes the valve driver
    assert report.ok, report.problems
    valve, encoder2 = drivers(channel)
    v, r = valve.devices.valves, encoder.devices.robot
    v.activate()
    r.activate()
    for _ in range(100):
        v.set_pressures([3.0e5, 1.4e5])
        valve.step(0.02)
    assert r.read_state().q[0] > 0.1  # agonist pressure turned the joint
    np.testing.assert_allclose(v.read_pressures().p, [3.0e5, 1.4e5], atol=600e3 / 2047)
    assert v.status().state.value == "active"
    with pytest.raises(SafetyLimitError):
        v.set_pressures([7e5, 0.0])  # the host refuses what the valves cannot do
    for driver in (valve, encoder, encoder2):
        driver.close()


def test_a_node_of_another_profile_is_refused():
    bus = can.Bus(interface="virtual", channel="wrong-profile")
    network = canopen.Network()
    network.connect(interface="virtual", channel="wrong-profile")
    dictionary = od.load_od(1)
    dictionary[0x1000].default = 0x00000192  # CiA 402, a drive
    impostor = canopen.LocalNode(1, dictionary)
    network.add_node(impostor)
    network.subscribe(0, lambda *_: network.send_message(0x701, b"\x00"))  # boots on reset
    with pytest.raises(DeviceInitializationError, match="expected profile 408"):
        drivers("wrong-profile", timeout=0.5)
    network.disconnect()
    bus.shutdown()


def test_missing_unit_times_out_with_a_clear_error():
    with pytest.raises(DeviceTimeoutError, match="handeye valve serve"):
        drivers("nobody-here", timeout=0.3)


def fault_by_watchdog(channel):
    """A host that stops commanding, so the unit's watchdog faults it: (valve, encoder)."""
    valve, encoder = drivers(channel, watchdog_periods=5)
    valve.devices.valves.activate()
    valve.devices.valves.set_pressures([2.5e5, 1.9e5])
    for _ in range(9):  # one SYNC with the set-points, then SYNCs without any
        valve.step(0.02)
    return valve, encoder


def test_watchdog_faults_the_unit_and_reset_brings_it_back(unit):
    units, channel = unit
    valve, encoder = fault_by_watchdog(channel)
    v = valve.devices.valves
    assert units.state_of(1) == "fault"
    assert wait_until(lambda: any(code == od.EMCY_CODES["rpdo_timeout"]
                                  for _, code, _ in valve.link.emcy))
    status = v.status()
    assert status.state.value == "fault" and status.faults
    v.reset_faults()
    v.set_pressures([2.5e5, 1.9e5])
    valve.step(0.02)
    assert units.state_of(1) == "active"
    assert v.status().state.value == "active"
    valve.close()
    encoder.close()


def test_a_unit_left_in_fault_is_reset_by_the_next_host(unit, caplog):
    units, channel = unit
    old, old_encoder = fault_by_watchdog(channel)
    assert units.state_of(1) == "fault"
    old_encoder.close()
    old.close()  # the old host leaves the unit as it was
    assert units.state_of(1) == "fault"
    valve, encoder = drivers(channel)
    try:
        assert "was in FAULT at start" in caplog.text
        v = valve.devices.valves
        v.activate()
        v.set_pressures([2.5e5, 1.9e5])
        valve.step(0.02)
        assert units.state_of(1) == "active" and v.status().state.value == "active"
    finally:
        valve.close()
        encoder.close()


def test_a_unit_that_stays_in_fault_stops_the_run_with_a_clear_error(unit, monkeypatch):
    units, channel = unit
    old, old_encoder = fault_by_watchdog(channel)
    old_encoder.close()
    old.close()
    # a unit deaf to every reset: it only says it booted
    monkeypatch.setattr(units, "_reset_application", lambda: [
        units._send(od.HEARTBEAT_BASE + nid, b"\x00") for nid in units.nodes])
    for node in units.nodes.values():
        monkeypatch.setattr(node, "control", lambda word: False)
    with pytest.raises(DeviceInitializationError, match="stays in FAULT after a fault reset"):
        drivers(channel)


def test_lost_master_heartbeat_puts_the_unit_in_its_safe_state(unit):
    units, channel = unit
    valve, encoder = drivers(channel, master_timeout=0.15)
    v = valve.devices.valves
    v.activate()
    v.set_pressures([2.5e5, 1.9e5])
    valve.step(0.02)
    assert units.state_of(1) == "active"
    # the host falls silent: no heartbeat, no SYNC
    try:
        assert wait_until(lambda: units.state_of(1) == "fault", timeout=2.0)
        assert wait_until(lambda: any(code == od.EMCY_CODES["heartbeat_lost"]
                                      for _, code, _ in valve.link.emcy))
    finally:
        valve.close()
        encoder.close()


def test_garbage_and_out_of_range_frames_are_counted_and_survived(unit):
    units, channel = unit
    valve, encoder = drivers(channel)
    v = valve.devices.valves
    v.activate()
    attacker = can.Bus(interface="virtual", channel=channel)
    garbage = [
        can.Message(arbitration_id=0x201, data=b"\x01\x02", is_extended_id=False),  # short RPDO
        can.Message(arbitration_id=0x000, data=b"\x01", is_extended_id=False),  # short NMT
        can.Message(arbitration_id=0x601, data=b"\x40\x00", is_extended_id=False),  # short SDO
        can.Message(arbitration_id=0x080, data=b"\x01\x02\x03", is_extended_id=False),
        can.Message(arbitration_id=0x123, data=b"\xff" * 8, is_extended_id=False),  # unknown
        can.Message(arbitration_id=0x1ABCDE, data=b"\x00", is_extended_id=True),
    ]
    for message in garbage:
        attacker.send(message)
    # a set-point beyond the 11-bit range: clamped, flagged and reported
    attacker.send(can.Message(arbitration_id=0x201, data=struct.pack("<hhH", 3000, -5, 1),
                              is_extended_id=False))
    assert wait_until(lambda: units.malformed >= 4 and units.unexpected >= 2)
    valve.step(0.02)
    status_word = valve.link.status_word(1)
    assert status_word & od.StatusBit.CLAMPED_AGONIST
    assert status_word & od.StatusBit.CLAMPED_ANTAGONIST
    assert status_word & od.StatusBit.MALFORMED_SEEN
    assert wait_until(lambda: any(code == od.EMCY_CODES["setpoint_clamped"]
                                  for _, code, _ in valve.link.emcy))
    assert v.read_pressures().p[0] <= 600e3
    assert valve.link.nodes[1].sdo[0x2003].raw == units.malformed  # counter over SDO
    v.set_pressures([2.2e5, 2.2e5])
    valve.step(0.02)  # still alive and answering
    attacker.shutdown()
    valve.close()
    encoder.close()


def test_bus_load_figures():
    assert frame_bits(8) == 135
    load = bus_load(nodes=5, period=0.02, heartbeat_time=0.1, bitrate=1_000_000)
    # per 20 ms: SYNC 55 bits + 5 nodes × (2 × 115 + 95); per 100 ms: 6 heartbeats × 65 bits
    assert load["bits_per_second"] == pytest.approx((55 + 5 * 325) / 0.02 + 6 * 65 / 0.1)
    assert load["load"] == pytest.approx(0.0879)
    assert bus_load(nodes=5, period=0.001, heartbeat_time=0.1, bitrate=125_000)["load"] > 1


def test_real_time_mode_keeps_its_own_clock():
    plant = SoftArmPlant(joints=1)
    bus = can.Bus(interface="virtual", channel="realtime")
    units = ServoValveUnits(plant, bus, lockstep=False, period=0.01)
    units.start()
    valve, encoder = None, None
    try:
        valve, encoder = drivers("realtime", lockstep=False, period=0.01,
                                 watchdog_periods=50)
        assert not valve.lockstep
        v, robot = valve.devices.valves, encoder.devices.robot
        v.activate()
        robot.activate()
        start = plant.time
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and robot.read_state().q[0] <= 0.05:
            v.set_pressures([3.0e5, 1.4e5])  # the host commands at its own pace
            time.sleep(0.02)
        assert robot.read_state().q[0] > 0.05  # the agonist turned the joint...
        assert plant.time - start > 0.1  # ...while the plant ran on the unit's clock
        assert units.syncs > 10  # the host's periodic SYNC reached the units
    finally:
        for driver in (valve, encoder):
            if driver is not None:
                driver.close()
        units.close()
        bus.shutdown()
        plant.close()


def test_vent_safe_state_empties_the_tubes(unit):
    units, channel = unit
    valve, encoder = drivers(channel, watchdog_periods=3, safe_state="vent")
    try:
        v = valve.devices.valves
        v.activate()
        for _ in range(20):
            v.set_pressures([3.0e5, 2.0e5])
            valve.step(0.02)
        assert v.read_pressures().p[0] > 2.5e5
        for _ in range(40):  # no set-points: the watchdog faults the unit, which vents
            valve.step(0.02)
        assert units.state_of(1) == "fault"
        np.testing.assert_allclose(v.read_pressures().p, 0.0, atol=600e3 / 2047)
    finally:
        valve.close()
        encoder.close()


def _sdo_download(node_id, index, sub, value, size):
    command = {1: 0x2F, 2: 0x2B, 4: 0x23}[size]
    data = struct.pack("<BHB", command, index, sub) + value.to_bytes(4, "little")
    return can.Message(arbitration_id=od.SDO_RX_BASE + node_id, data=data, is_extended_id=False)


def test_a_host_connecting_late_is_not_taken_for_a_lost_master(unit):
    units, _channel = unit
    time.sleep(0.3)  # the unit has been serving longer than the consumer timeout below
    units.handle(_sdo_download(1, 0x1016, 1, (od.MASTER_NODE_ID << 16) | 150, 4))
    units.handle(_sdo_download(1, 0x6040, 0, 0x1, 2))
    units._check_master(time.monotonic())  # a supervision tick before the first heartbeat
    assert units.state_of(1) == "active"
