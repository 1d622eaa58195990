"""The CAN path: its cost against the in-process run, and how fast the units cycle.

1. Wall time of the SoftArm PID scenario through CAN (lock-step, virtual bus, units in
   this process on their own threads) against the in-process scenario, same run.
2. Lock-step cycles per second (SYNC, plant period, TPDOs back) for 1 and 5 joints, and
   the bus-physics limit of the same traffic at 1 Mbit/s (worst-case bit stuffing).

    python benchmarks/can_hil.py            # full
    python benchmarks/can_hil.py --short    # correctness only (CI)
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from tempfile import TemporaryDirectory

import can
import numpy as np

from handeye_drivers.can.busload import frame_bits
from handeye_drivers.can.host import CanEncoderDriver, CanValveDriver
from handeye_drivers.can.unit import ServoValveUnits
from handeye_hal.runner import plant_seed, run_scenario
from handeye_hal.scenario import load_scenario
from handeye_plants.softarm import SoftArmPlant

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def scenario_ratio(duration: float) -> dict[str, float]:
    overrides = [f"duration={duration}"]
    can_overrides = overrides + [f'drivers.{i}.channel="bench"' for i in (0, 1)]
    with TemporaryDirectory() as work:
        start = time.perf_counter()
        run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid.toml", overrides),
                     Path(work) / "in-process", progress=False)
        in_process = time.perf_counter() - start
        plant = SoftArmPlant(joints=1)
        plant.reset(plant_seed(1))
        bus = can.Bus(interface="virtual", channel="bench")
        units = ServoValveUnits(plant, bus, lockstep=True, period=0.02)
        units.start()
        start = time.perf_counter()
        result = run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid-can.toml",
                                            can_overrides), Path(work) / "can", progress=False)
        through_can = time.perf_counter() - start
        units.close()
        bus.shutdown()
        plant.close()
    ticks = result.ticks
    return {"in_process_s": in_process, "can_s": through_can, "ratio": through_can / in_process,
            "added_per_period_ms": 1e3 * (through_can - in_process) / ticks,
            "added_share_of_20ms": (through_can - in_process) / ticks / 0.02}


def cycle_rate(joints: int, cycles: int) -> dict[str, float]:
    channel = f"rate-{joints}"
    plant = SoftArmPlant(joints=joints)
    bus = can.Bus(interface="virtual", channel=channel)
    units = ServoValveUnits(plant, bus, lockstep=True, period=0.001)
    units.start()
    node_ids = tuple(range(1, joints + 1))
    valve = CanValveDriver(interface="virtual", channel=channel, node_ids=node_ids,
                           period=0.001)
    encoder = CanEncoderDriver(interface="virtual", channel=channel, node_ids=node_ids)
    valves = valve.devices.valves
    assert valves is not None
    valves.activate()
    p = np.full(2 * joints, 2.2e5)
    start = time.perf_counter()
    for _ in range(cycles):
        valves.set_pressures(p)
        valve.step(0.001)
    rate = cycles / (time.perf_counter() - start)
    valve.close()
    encoder.close()
    units.close()
    bus.shutdown()
    plant.close()
    bits = frame_bits(0) + joints * (2 * frame_bits(6) + frame_bits(4))
    return {"joints": joints, "lockstep_cycles_per_s": rate,
            "bus_limit_cycles_per_s_1Mbit": 1e6 / bits}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    duration = 2 * math.pi if args.short else 10 * math.pi
    cycles = 100 if args.short else 2000
    s = scenario_ratio(duration)
    rates = [cycle_rate(1, cycles), cycle_rate(5, cycles)]
    if args.json:
        print(json.dumps({"scenario": s, "rates": rates}, indent=2))
        return
    print("SoftArm PID scenario, lock-step over a virtual bus"
          + (" (short run: not a measurement)" if args.short else ""))
    print(f"  in-process {s['in_process_s']:.2f} s, through CAN {s['can_s']:.2f} s: "
          f"ratio {s['ratio']:.2f}x, {s['added_per_period_ms']:.2f} ms added per period "
          f"({100 * s['added_share_of_20ms']:.1f} % of 20 ms)")
    for r in rates:
        print(f"  {r['joints']} joint(s): {r['lockstep_cycles_per_s']:.0f} lock-step cycles/s "
              f"(plant 1 ms per cycle); bus limit at 1 Mbit/s "
              f"{r['bus_limit_cycles_per_s_1Mbit']:.0f} cycles/s")


if __name__ == "__main__":
    main()
