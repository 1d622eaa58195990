"""Real-time factor of the SoftArm plant (simulated seconds per wall second).

For 1, 3 and 5 joints, 1 ms RK4 steps, 20 ms control period, everything on (valve
dynamics with rate limit, 11-bit quantisation, hysteresis, creep, encoder noise), driven
through the PressureValve interface by a sine pressure programme. The baseline, measured in
the same run, is the same model with the muscle law as a plain Python force callback.

    python benchmarks/softarm_rtf.py            # full measurement
    python benchmarks/softarm_rtf.py --short    # seconds-long correctness run (CI)
    python benchmarks/softarm_rtf.py --json     # figures as JSON
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from handeye_plants.softarm import SoftArmPlant

PERIOD = 0.02


def real_time_factor(joints: int, force_law: str, seconds: float, repeats: int) -> float:
    """Best of ``repeats`` runs of ``seconds`` simulated time [s/s]."""
    best = 0.0
    plant = SoftArmPlant(joints=joints, force_law=force_law)  # type: ignore[arg-type]
    valves, robot = plant.devices.valves, plant.devices.robot
    assert valves is not None and robot is not None
    with valves, robot:
        for _ in range(repeats):
            plant.reset(1)
            ticks = round(seconds / PERIOD)
            start = time.perf_counter()
            for i in range(ticks):
                dp = 1.5e5 * math.sin(i * PERIOD)
                valves.set_pressures(np.tile([2.2e5 + dp / 2, 2.2e5 - dp / 2], joints))
                robot.read_state()
                plant.step(PERIOD)
            best = max(best, ticks * PERIOD / (time.perf_counter() - start))
    plant.close()
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="quick correctness run")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    seconds, baseline_seconds, repeats = (1.0, 0.2, 1) if args.short else (20.0, 3.0, 3)
    rows = []
    for joints in (1, 3, 5):
        symbolic = real_time_factor(joints, "symbolic", seconds, repeats)
        python = real_time_factor(joints, "python", baseline_seconds, repeats)
        if not (symbolic > 0 and python > 0):
            raise SystemExit("benchmark produced no measurement")
        rows.append({"joints": joints, "rtf_symbolic": round(symbolic, 1),
                     "rtf_python_callback": round(python, 1),
                     "ratio": round(symbolic / python, 2)})
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"SoftArm real-time factor, 1 ms RK4, {PERIOD * 1e3:.0f} ms control period, "
          "all effects on" + (" (short run: not a measurement)" if args.short else ""))
    print(f"{'joints':>6} {'symbolic':>10} {'python cb':>10} {'ratio':>7}")
    for row in rows:
        print(f"{row['joints']:>6} {row['rtf_symbolic']:>9.1f}x {row['rtf_python_callback']:>9.1f}x"
              f" {row['ratio']:>6.2f}x")


if __name__ == "__main__":
    main()
