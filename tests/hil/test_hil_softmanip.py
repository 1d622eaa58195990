"""Hardware-in-the-loop: the soft manipulator's chambers through the CANopen units.

The manipulator has no joints: one unit per chamber (one valve channel per node, no
position value). In lock-step mode a pressure programme sent through ``can-valve``
must drive the plant exactly as the same set-points sent in-process: the same pressure
readings and, in-process, the same tip pose and camera frames.
"""

import math
import sys
import textwrap

import can
import numpy as np
import pytest

from handeye_drivers.can import objects as od
from handeye_drivers.can.host import CanValveDriver
from handeye_drivers.can.unit import ServoValveUnits
from handeye_hal.runner import plant_seed
from handeye_plants.softmanip import SoftManipulatorPlant

from ..conftest import REPO
from .namespace import SKIP_REASON, namespace_available, serve_and_run

pytestmark = pytest.mark.hil

TICKS = 60
CHAMBERS = ("chamber1", "chamber2", "chamber3")


def programme(k):
    """Chamber set-points [Pa] at tick ``k``: a slow turn of the bending direction."""
    phase = 2 * math.pi * k / TICKS
    p = 120e3 * np.array([math.cos(phase), math.cos(phase - 2.1), math.cos(phase + 2.1)])
    return np.clip(p, 0.0, None)


def on_the_wire(p, supply):
    """What the units receive: the host's 11-bit counts, back in pascals."""
    return np.array([od.counts_to_pascal(od.pascal_to_counts(x, supply), supply) for x in p])


def in_process(seed):
    plant = SoftManipulatorPlant()
    plant.reset(plant_seed(seed))
    for device in plant.devices.present().values():
        device.activate()
    readings, frames = [], []
    for k in range(TICKS):
        plant.devices.valves.set_pressures(on_the_wire(programme(k), plant.max_pressure))
        plant.step(0.02)
        readings.append(plant.devices.valves.read_pressures().p)
        frames.append(plant.devices.camera.capture().image)
    return plant, np.array(readings), frames


def test_virtual_bus_drives_the_chambers_as_in_process():
    reference, expected, expected_frames = in_process(seed=1)
    plant = SoftManipulatorPlant()
    bus = can.Bus(interface="virtual", channel="hil-soft")
    units = ServoValveUnits(plant, bus, lockstep=True, period=0.02, reset_seed=plant_seed(1))
    units.start()
    driver = CanValveDriver(interface="virtual", channel="hil-soft", node_ids=(1, 2, 3),
                            joint_names=CHAMBERS, channels_per_node=1)
    try:
        valves = driver.devices.valves
        valves.activate()
        plant.devices.camera.activate()
        assert valves.channel_names == CHAMBERS
        readings, frames = [], []
        for k in range(TICKS):
            valves.set_pressures(programme(k))
            driver.step(0.02)
            readings.append(valves.read_pressures().p)
            frames.append(plant.devices.camera.capture().image)
    finally:
        driver.close()
        units.close()
        bus.shutdown()
        plant.close()
        reference.close()
    # the readings come back as 11-bit counts of the 12-bit plant readings
    wire = np.array([on_the_wire(r, reference.max_pressure) for r in expected])
    np.testing.assert_allclose(np.array(readings), wire, atol=1e-9)
    np.testing.assert_array_equal(plant.truth()["tip_position"],
                                  reference.truth()["tip_position"])
    assert all(np.array_equal(a, b) for a, b in zip(frames, expected_frames, strict=True))
    assert plant.truth()["tip_position"][0] != 0.0  # it did bend


@pytest.mark.skipif(not namespace_available(), reason=SKIP_REASON)
def test_udp_multicast_units_in_another_process(tmp_path):
    reference, expected, _ = in_process(seed=1)
    reference.close()
    host = tmp_path / "host.py"
    host.write_text(textwrap.dedent(f"""\
        import sys
        sys.path.insert(0, "{REPO}")
        import numpy as np
        from handeye_drivers.can.host import CanValveDriver
        from tests.hil.test_hil_softmanip import CHAMBERS, TICKS, programme
        driver = CanValveDriver(interface="udp_multicast", channel="239.74.163.3",
                                node_ids=(1, 2, 3), joint_names=CHAMBERS, channels_per_node=1)
        valves = driver.devices.valves
        valves.activate()
        readings = []
        for k in range(TICKS):
            valves.set_pressures(programme(k))
            driver.step(0.02)
            readings.append(valves.read_pressures().p)
        driver.close()
        np.save("{tmp_path}/readings.npy", np.array(readings))
    """))
    _, server = serve_and_run(
        tmp_path, "--plant soft-manipulator --interface udp_multicast "
                  "--channel 239.74.163.3 --lockstep --seed 1", f"{sys.executable} {host}")
    assert "serving 3 servo-valve node(s)" in server
    wire = np.array([on_the_wire(r, 300e3) for r in expected])
    np.testing.assert_allclose(np.load(tmp_path / "readings.npy"), wire, atol=1e-9)
