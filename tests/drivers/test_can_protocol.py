"""The CANopen rules the servo-valve unit keeps (docs/can-protocol.md), one test each."""

import io
import struct
import time

import can
import canopen
import numpy as np
import pytest
from canopen.sdo.exceptions import SdoAbortedError

from handeye_drivers.can import link
from handeye_drivers.can import objects as od
from handeye_drivers.can.host import CanEncoderDriver, CanValveDriver
from handeye_hal.runner import plant_seed

from .test_can_unit import drivers, wait_until


def remote(channel, node_id=1):
    """canopen's own client for node ``node_id`` on ``channel`` (a second host)."""
    network = canopen.Network()
    network.connect(interface="virtual", channel=channel)
    node = network.add_node(node_id, od.load_od(node_id))
    return network, node


def test_only_the_configured_masters_heartbeat_feeds_the_watchdog(unit):
    units, channel = unit
    valve, encoder = drivers(channel, master_timeout=0.3)
    v = valve.devices.valves
    v.activate()
    v.set_pressures([2.5e5, 1.9e5])
    valve.step(0.02)  # the master's heartbeat goes with each SYNC: monitoring is on
    assert units.state_of(1) == "active"
    other = can.Bus(interface="virtual", channel=channel)
    try:
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline and units.state_of(1) != "fault":
            # traffic that is not the master's heartbeat: NMT for another node, another
            # node's heartbeat, SYNC-free noise
            other.send(can.Message(arbitration_id=0x000, data=b"\x01\x32",
                                   is_extended_id=False))
            other.send(can.Message(arbitration_id=0x705, data=b"\x05", is_extended_id=False))
            time.sleep(0.02)
        assert units.state_of(1) == "fault"  # the master's silence is noticed anyway
        assert wait_until(lambda: any(code == od.EMCY_CODES["heartbeat_lost"]
                                      for _, code, _ in valve.link.emcy))
    finally:
        other.shutdown()
        valve.close()
        encoder.close()


def test_a_normal_end_trips_no_watchdog_and_the_next_run_starts_clean(unit):
    units, channel = unit
    units.reset_seed = plant_seed(1)  # as `handeye valve serve --seed 1` serves it
    first = []
    for _ in range(2):
        valve, encoder = drivers(channel, master_timeout=0.2)
        v, r = valve.devices.valves, encoder.devices.robot
        v.activate()
        r.activate()
        angles = []
        for _ in range(50):
            v.set_pressures([3.0e5, 1.4e5])
            valve.step(0.02)
            angles.append(r.read_state().q[0])
        emcy = list(valve.link.emcy)
        valve.close()  # the protocol's order: disabled, pre-operational, closed
        encoder.close()
        time.sleep(0.4)  # twice the master timeout of silence
        assert units.state_of(1) == "disabled"  # no FAULT, no EMCY at the end
        assert not any(code == od.EMCY_CODES["heartbeat_lost"] for _, code, _ in emcy)
        first.append(angles)
    np.testing.assert_array_equal(first[0], first[1])  # the second run is the first again


def test_a_run_after_a_crashed_host_is_the_same_run(unit):
    units, channel = unit
    units.reset_seed = plant_seed(1)  # as `handeye valve serve --seed 1` serves it

    def run():
        valve, encoder = drivers(channel, master_timeout=0.2)
        v, r = valve.devices.valves, encoder.devices.robot
        v.activate()
        r.activate()
        angles = []
        for _ in range(30):
            v.set_pressures([3.0e5, 1.4e5])
            valve.step(0.02)
            angles.append(r.read_state().q[0])
        return valve, encoder, angles

    valve, encoder, reference = run()
    valve.close()
    encoder.close()
    crashed, crashed_encoder, _ = run()  # this host dies: no orderly end ...
    assert wait_until(lambda: units.state_of(1) == "fault", timeout=2.0)  # ... the unit faults
    crashed.valves.close()  # what dies with the process: its devices, its connection
    crashed_encoder.robot.close()
    crashed.link.network.disconnect()
    link._LINKS.clear()
    valve, encoder, again = run()
    valve.close()
    encoder.close()
    np.testing.assert_array_equal(again, reference)  # reset to power-on, plant and all


def test_sdo_expedited_and_segmented_transfers_and_abort_codes(unit):
    _units, channel = unit
    network, node = remote(channel)
    try:
        assert node.sdo[0x1000].raw & 0xFFFF == 408
        assert node.sdo[0x1018][2].raw == od.PRODUCT  # identity, mandatory in CiA 301
        node.sdo.download(0x2000, 0, struct.pack("<H", 7), force_segment=True)  # segmented
        assert node.sdo.upload(0x2000, 0) == struct.pack("<H", 7)
        assert node.sdo[0x2000].raw == 7
        node.sdo[0x2000].raw = 9  # expedited
        assert node.sdo[0x2000].raw == 9
        for action, code in (
                (lambda: node.sdo.upload(0x5555, 0), 0x06020000),  # no such object
                (lambda: node.sdo.upload(0x1018, 9), 0x06090011),  # no such sub-index
                (lambda: node.sdo.download(0x1000, 0, b"\0\0\0\0"), 0x06010002),  # read only
                (lambda: node.sdo.download(0x2000, 0, struct.pack("<H", 0)), 0x06090032),
                (lambda: node.sdo.download(0x2000, 0, struct.pack("<H", 20000)), 0x06090031),
                (lambda: node.sdo.download(0x2000, 0, b"\x01"), 0x06070010),  # length
                (lambda: node.sdo.download(0x2002, 0, struct.pack("<I", 1),
                                           force_segment=True), 0x06010002)):
            with pytest.raises(SdoAbortedError) as aborted:
                action()
            assert aborted.value.code == code
    finally:
        network.disconnect()


@pytest.mark.parametrize("frame", [(0x080, b"\x01\x02"), (0x000, b"\x01")],
                         ids=["SYNC", "NMT"])
def test_a_first_malformed_sync_or_nmt_raises_emcy_from_every_node(unit, frame):
    units, channel = unit
    network, _node = remote(channel)
    seen = []
    network.subscribe(od.EMCY_BASE + 1, lambda cob, data, t: seen.append(bytes(data)))
    try:
        sender = can.Bus(interface="virtual", channel=channel)
        sender.send(can.Message(arbitration_id=frame[0], data=frame[1], is_extended_id=False))
        assert wait_until(lambda: any(struct.unpack_from("<H", d)[0] == 0x8210 for d in seen))
        assert units.malformed == 1
        sender.shutdown()
    finally:
        network.disconnect()


def test_the_eds_is_canopens_own_export_and_reads_back():
    text = od.eds_text()
    source = io.StringIO(text)
    source.name = "unit.eds"
    dictionary = canopen.import_od(source, node_id=5)
    assert isinstance(dictionary[0x1018], canopen.objectdictionary.ODRecord)
    assert isinstance(dictionary[0x1400], canopen.objectdictionary.ODRecord)  # mixed types
    assert isinstance(dictionary[0x6380], canopen.objectdictionary.ODArray)
    assert dictionary[0x1400][1].default == 0x205  # $NODEID+0x200 for node 5
    assert "[MandatoryObjects]" in text and "3=0x1018" in text


def test_eds_utils_validates_the_exported_eds_and_it_is_the_same_every_time(tmp_path):
    """eds-utils' own validator, as a CANopen engineer runs it, on `handeye valve eds`."""
    import shutil
    import subprocess
    import sys

    exported = []
    for _ in range(2):
        result = subprocess.run([sys.executable, "-m", "handeye_hal.cli", "valve", "eds"],
                                capture_output=True, text=True, check=True)
        exported.append(result.stdout)
    assert exported[0] == exported[1]  # no dates or times of the moment in it
    assert exported[0].endswith("\n") and not exported[0].endswith("\n\n")
    path = tmp_path / "unit.eds"
    path.write_text(exported[0])
    validator = shutil.which("eds-validate")
    assert validator is not None, "eds-utils is in the drivers' test extra"
    checked = subprocess.run([validator, str(path)], capture_output=True, text=True,
                             check=False, timeout=120)
    report = checked.stdout + checked.stderr
    assert checked.returncode == 0 and not report.strip(), report[-3000:]
    assert "EDSVersion=4.0" in exported[0] and "PDOMapping=0x" not in exported[0]


def test_an_independent_master_identifies_the_unit_by_name(unit):
    """canopen's RemoteNode reads 0x1008-0x100A; the name takes a segmented upload."""
    _units, channel = unit
    network = canopen.Network()
    network.connect(interface="virtual", channel=channel)
    try:
        node = network.add_node(1, od.load_od(1))
        name = node.sdo[0x1008].raw
        assert name == od.DEVICE_NAME and len(name.encode()) > 4  # > 4 bytes: segmented
        assert node.sdo[0x1009].raw == od.HARDWARE_VERSION
        assert node.sdo[0x100A].raw.startswith("handeye-drivers ")
        with pytest.raises(canopen.SdoAbortedError):
            node.sdo[0x1008].raw = "renamed"  # const
    finally:
        network.disconnect()


def test_the_master_example_of_docs_can_protocol_runs(unit, tmp_path, capsys, monkeypatch):
    """docs/can-protocol.md's master example as written, its bus moved to this test's
    virtual channel and its EDS exported beside it."""
    from ..conftest import REPO

    _units, channel = unit
    text = (REPO / "docs" / "can-protocol.md").read_text()
    block = text[text.index("<!-- master-example -->"):]
    code = block[block.index("```python\n") + 10:]
    code = code[:code.index("```")]
    assert 'interface="socketcan", channel="vcan0"' in code
    code = code.replace('interface="socketcan", channel="vcan0"',
                        f'interface="virtual", channel="{channel}"')
    (tmp_path / "servo-valve.eds").write_text(od.eds_text())
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "can-protocol.md", "exec"), {})  # the documentation's own code
    out = capsys.readouterr().out.splitlines()
    assert out[0] == od.DEVICE_NAME
    actual, _position, state = out[1].split()
    assert int(actual) > 0 and state == "ACTIVE"


def test_bus_options_pass_through_and_the_trace_takes_any_format(unit, tmp_path):
    _units, channel = unit
    valve = CanValveDriver(interface="virtual", channel=channel, joint_names=("j2",),
                           bus_options={"receive_own_messages": False}, trace="traffic.asc")
    encoder = CanEncoderDriver(interface="virtual", channel=channel, joint_names=("j2",),
                               bus_options={"receive_own_messages": False})
    valve.attach_run_directory(tmp_path)
    v = valve.devices.valves
    v.activate()
    for _ in range(5):
        v.set_pressures([2.0e5, 2.0e5])
        valve.step(0.02)
    valve.close()
    encoder.close()
    trace = list(can.LogReader(str(tmp_path / "traffic.asc")))
    syncs = [m for m in trace if m.arbitration_id == od.SYNC]
    answers = [m for m in trace if m.arbitration_id == od.TPDO1_BASE + 1]
    assert len(syncs) == 5 and len(answers) >= 5  # both directions, from the one bus
    with pytest.raises(Exception, match="trace"):
        CanValveDriver(interface="virtual", channel=channel, trace="traffic.xyz")
