"""A live servo-valve unit on an in-process ``virtual`` bus, for driver tests."""

import itertools

import can
import pytest

from handeye_drivers.can.unit import ServoValveUnits
from handeye_hal.runner import plant_seed
from handeye_plants.softarm import SoftArmPlant

_channels = itertools.count()


@pytest.fixture
def unit():
    """(units, channel): one SoftArm joint served on a fresh virtual channel."""
    channel = f"test-{next(_channels)}"
    plant = SoftArmPlant(joints=1)
    plant.reset(plant_seed(1))
    bus = can.Bus(interface="virtual", channel=channel)
    units = ServoValveUnits(plant, bus, lockstep=True, period=0.02)  # no reset_seed: the
    # plant is reset only here, so a test sees its own steps accumulate
    units.start()
    yield units, channel
    units.close()
    bus.shutdown()
    plant.close()
