"""A flood on the host's bus: which frame rate on an unused identifier a lock-step run keeps
its cycle under, against the same run without a flood.

The servo-valve unit (one SoftArm joint) serves a virtual bus in this process; the host
drivers run lock-step cycles (set-points, SYNC, the answers) as fast as they go for a
fixed wall time while a sender floods identifier 0x123 at a paced rate (bursts every
10 ms). Printed per rate: the cycles per second, their ratio to the rate without a flood,
the frames the host skipped, and whether a cycle timed out (the run would have failed).
A 1 Mbit/s bus carries about 8k frames/s (worst-case stuffing of 8-byte frames).

    python benchmarks/can_flood.py            # 0, 2k, 8k, 17k, 30k frames/s, 4 s each
    python benchmarks/can_flood.py --short    # correctness only (CI)
"""

from __future__ import annotations

import argparse
import json
import threading
import time

import can

from handeye_drivers.can.host import CanEncoderDriver, CanValveDriver
from handeye_drivers.can.unit import ServoValveUnits
from handeye_hal.errors import DeviceTimeoutError
from handeye_plants.softarm import SoftArmPlant

BURST_PERIOD = 0.01
"""The flood's frames go out in bursts this far apart [s]."""


def _flood(channel: str, rate: float, stop: threading.Event, sent: list[int]) -> None:
    bus = can.Bus(interface="virtual", channel=channel)
    message = can.Message(arbitration_id=0x123, data=b"\xff" * 8, is_extended_id=False)
    per_burst = max(1, round(rate * BURST_PERIOD))
    next_burst = time.monotonic()
    try:
        while not stop.is_set():
            for _ in range(per_burst):
                bus.send(message)
            sent[0] += per_burst
            next_burst += BURST_PERIOD
            time.sleep(max(0.0, next_burst - time.monotonic()))
    finally:
        bus.shutdown()


def cycles_under(rate: float, seconds: float, channel: str) -> dict[str, float]:
    """Lock-step cycles for ``seconds`` of wall time under a flood of ``rate`` frames/s."""
    plant = SoftArmPlant(joints=1)
    unit_bus = can.Bus(interface="virtual", channel=channel)
    units = ServoValveUnits(plant, unit_bus, lockstep=True, period=0.02)
    units.start()
    valve = CanValveDriver(interface="virtual", channel=channel, joint_names=("j2",),
                           timeout=0.5)
    encoder = CanEncoderDriver(interface="virtual", channel=channel, joint_names=("j2",))
    stop, sent = threading.Event(), [0]
    flooder = threading.Thread(target=_flood, args=(channel, rate, stop, sent), daemon=True)
    cycles, timed_out = 0, False
    try:
        valves = valve.valves
        valves.activate()
        if rate:
            flooder.start()
        started = time.monotonic()
        while time.monotonic() - started < seconds:
            valves.set_pressures([2.5e5, 1.9e5])
            try:
                valve.step(0.02)
            except DeviceTimeoutError:
                timed_out = True
                break
            cycles += 1
        elapsed = time.monotonic() - started
    finally:
        stop.set()
        if flooder.is_alive():
            flooder.join()
        skipped = valve.link.bus.skipped
        valve.close()
        encoder.close()
        units.close()
        unit_bus.shutdown()
        plant.close()
    return {"rate": rate, "offered_per_s": sent[0] / elapsed, "cycles_per_s": cycles / elapsed,
            "skipped": float(skipped), "timed_out": float(timed_out)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="correctness only (CI)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rates, seconds = ((0.0, 8000.0), 0.5) if args.short else \
        ((0.0, 2000.0, 8000.0, 17000.0, 30000.0), 4.0)
    rows = [cycles_under(rate, seconds, f"flood-{k}") for k, rate in enumerate(rates)]
    base = rows[0]["cycles_per_s"]
    for row in rows:
        row["ratio_to_no_flood"] = row["cycles_per_s"] / base
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"{'flood [frames/s]':>17} {'offered':>9} {'cycles/s':>9} {'ratio':>6} "
          f"{'skipped':>8} timed out")
    for row in rows:
        print(f"{row['rate']:17.0f} {row['offered_per_s']:9.0f} {row['cycles_per_s']:9.1f} "
              f"{row['ratio_to_no_flood']:6.2f} {row['skipped']:8.0f} "
              f"{'yes' if row['timed_out'] else 'no'}")
    if args.short:  # correctness: a flood a 1 Mbit/s bus can carry must not stop the cycle
        assert not rows[1]["timed_out"] and rows[1]["skipped"] > 0, rows[1]


if __name__ == "__main__":
    main()
