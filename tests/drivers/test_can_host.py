"""The host drivers against what real buses bring: wrong-length PDOs, floods on other
identifiers, an NMT stop from elsewhere, a lost host in lock-step; and a trace a CAN
engineer can read (each frame once, its direction, time in order, the whole session)."""

import struct
import threading
import time

import can
import numpy as np
import pytest

from handeye_drivers.can import objects as od
from handeye_hal.errors import DeviceOperationError

from .test_can_unit import drivers, wait_until


def frame(cob, data):
    return can.Message(arbitration_id=cob, data=data, is_extended_id=False)


@pytest.mark.parametrize(("cob", "data"), [(0x281, b"\x01\x02"), (0x181, b"\x01\x02\x03"),
                                           (0x181, b"\x00" * 8)])
def test_a_pdo_of_the_wrong_length_is_counted_and_dropped(unit, cob, data):
    _, channel = unit
    valve, encoder = drivers(channel)
    other = can.Bus(interface="virtual", channel=channel)
    try:
        v, robot = valve.devices.valves, encoder.devices.robot
        v.activate()
        robot.activate()
        for i in range(20):
            v.set_pressures([2.5e5, 1.9e5])
            valve.step(0.02)
            if i == 5:
                other.send(frame(cob, data))
                assert wait_until(lambda: valve.link.malformed.get(cob) == 1)
            v.read_pressures()  # the last good PDOs: never the short one
            robot.read_state()
        assert valve.link.malformed == {cob: 1}
        assert np.isfinite(robot.read_state().q).all()
    finally:
        other.shutdown()
        valve.close()
        encoder.close()


def test_a_flood_on_other_identifiers_is_skipped_and_the_cycle_kept(unit, tmp_path):
    """About twice what a 1 Mbit/s bus carries (8k frames/s), for the whole run."""
    units, channel = unit
    valve, encoder = drivers(channel, timeout=1.0)
    valve.attach_run_directory(tmp_path)
    flood = can.Bus(interface="virtual", channel=channel)
    stop = threading.Event()
    sent = [0]

    def flooding():
        message = frame(0x123, b"\xff" * 8)
        while not stop.is_set():
            for _ in range(170):  # ~17k frames/s in bursts of 10 ms
                flood.send(message)
            sent[0] += 170
            time.sleep(0.01)

    thread = threading.Thread(target=flooding, daemon=True)
    try:
        v = valve.devices.valves
        v.activate()
        thread.start()
        started, ticks = time.monotonic(), 0
        while time.monotonic() - started < 2.0:  # lock-step as fast as it goes, for 2 s
            v.set_pressures([2.5e5, 1.9e5])
            valve.step(0.02)
            ticks += 1
    finally:
        stop.set()
        thread.join()
        flood.shutdown()
        valve.close()
        encoder.close()
    assert units.state_of(1) != "fault"
    assert sent[0] > 12000 and valve.link.bus.skipped > 0.5 * sent[0], (sent, ticks)
    assert ticks > 100  # (a stall would end in a DeviceTimeoutError)
    trace = list(can.LogReader(str(tmp_path / "can.log")))
    assert not any(m.arbitration_id == 0x123 for m in trace)


def test_an_nmt_stop_from_elsewhere_is_named_at_once(unit):
    _, channel = unit
    valve, encoder = drivers(channel, timeout=3.0, heartbeat_time=0.05)
    other = can.Bus(interface="virtual", channel=channel)
    try:
        v = valve.devices.valves
        v.activate()
        valve.step(0.02)
        other.send(frame(od.NMT, bytes([0x02, 1])))  # stop node 1
        assert wait_until(lambda: valve.link.nmt_states.get(1) == 0x04)
        started = time.monotonic()
        with pytest.raises(DeviceOperationError, match=r"nodes \[1\] report NMT state "
                                                       r"stopped \(heartbeat 0x04\)"):
            valve.step(0.02)
        assert time.monotonic() - started < 1.0  # not the 3 s timeout
    finally:
        other.shutdown()
        valve.close()
        encoder.close()


def test_a_lost_host_in_lockstep_vents_and_the_actual_values_say_so(unit):
    units, channel = unit
    valve, encoder = drivers(channel, safe_state="vent", master_timeout=0.15)
    v = valve.devices.valves
    v.activate()
    for _ in range(20):
        v.set_pressures([3.0e5, 2.0e5])
        valve.step(0.02)
    assert v.read_pressures().p[0] > 2.5e5
    try:
        # the host falls silent: no SYNC, no heartbeat; the unit vents on its own clock
        assert wait_until(lambda: units.state_of(1) == "fault", timeout=2.0)
        assert wait_until(lambda: units.binding.valves.read_pressures().p.max() < 1e3,
                          timeout=3.0)
        node = units.nodes[1]
        assert wait_until(lambda: node.values[(0x6381, 1)] <= 1 and
                          node.values[(0x6381, 2)] <= 1, timeout=1.0)
    finally:
        valve.close()
        encoder.close()


def test_the_trace_shows_each_frame_once_with_its_direction_in_order(unit, tmp_path):
    _, channel = unit
    valve, encoder = drivers(channel, bus_options={"receive_own_messages": True})
    valve.attach_run_directory(tmp_path)  # after the start-up, as the runner does
    v = valve.devices.valves
    v.activate()
    for _ in range(30):
        v.set_pressures([2.5e5, 1.9e5])
        valve.step(0.02)
    valve.close()
    encoder.close()
    trace = list(can.LogReader(str(tmp_path / "can.log")))
    syncs = [m for m in trace if m.arbitration_id == od.SYNC and not m.data]
    assert len(syncs) == 30 and not any(m.is_rx for m in syncs)  # once each, sent
    assert all(not m.is_rx for m in trace if m.arbitration_id in (0x201, od.NMT, 0x601))
    assert all(m.is_rx for m in trace if m.arbitration_id in (0x181, 0x281, 0x581, 0x701))
    stamps = [m.timestamp for m in trace]
    assert stamps == sorted(stamps)
    first_sync = next(i for i, m in enumerate(trace) if m.arbitration_id == od.SYNC)
    resets = [i for i, m in enumerate(trace)
              if m.arbitration_id == od.NMT and bytes(m.data) == b"\x81\x00"]
    assert resets and resets[0] < first_sync  # the start-up NMT reset is in it
    sdo = [m for m in trace if m.arbitration_id == 0x601]
    assert len(sdo) >= 5  # the start-up configuration is in it
    writes = {struct.unpack("<H", bytes(m.data[1:3]))[0] for m in sdo}
    assert {0x2000, 0x2001, 0x1017, 0x6040} <= writes
