"""Real-time factor of the SoftArm plant (simulated seconds per wall second).

For 1, 3 and 5 joints, 20 ms control period, everything on (valve dynamics with rate limit,
11-bit quantisation, hysteresis, creep, encoder noise), driven through the PressureValve
interface by a sine pressure programme, at the plant's defaults (RK67, 5 ms steps). Two
baselines are measured in the same run: the previous default (RK44 at 1 ms; both within
5e-4 deg of a fine reference, ``softarm_peer.py``) and the muscle law as a plain Python
force callback.

    python benchmarks/softarm_rtf.py            # full measurement
    python benchmarks/softarm_rtf.py --short    # seconds-long correctness run (CI)
    python benchmarks/softarm_rtf.py --json     # figures as JSON
    python benchmarks/softarm_rtf.py --profile  # and where a period of 5 joints goes
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from handeye_plants.softarm import SoftArmPlant

PERIOD = 0.02


def real_time_factor(joints: int, seconds: float, repeats: int, **options: str | float
                     ) -> float:
    """Best of ``repeats`` runs of ``seconds`` simulated time [s/s]."""
    best = 0.0
    plant = SoftArmPlant(joints=joints, **options)  # type: ignore[arg-type]
    valves, robot = plant.devices.valves, plant.devices.robot
    assert valves is not None and robot is not None
    with valves, robot:
        for _ in range(repeats):
            plant.reset(1)
            best = max(best, seconds / drive_sine(plant, joints, round(seconds / PERIOD)))
    plant.close()
    return best


def drive_sine(plant: SoftArmPlant, joints: int, ticks: int) -> float:
    """The sine pressure programme through the devices for ``ticks`` periods; wall time [s]."""
    valves, robot = plant.devices.valves, plant.devices.robot
    assert valves is not None and robot is not None
    start = time.perf_counter()
    for i in range(ticks):
        dp = 1.5e5 * math.sin(i * PERIOD)
        valves.set_pressures(np.tile([2.2e5 + dp / 2, 2.2e5 - dp / 2], joints))
        robot.read_state()
        plant.step(PERIOD)
    return time.perf_counter() - start


def period_profile(joints: int, seconds: float) -> dict[str, float]:
    """Where a 20 ms period goes at the defaults [us per period], by wrapping each part
    of the plant's step and the device calls with a timer (about 0.2 us each)."""
    from unittest import mock

    from handeye_plants.softarm.rubber import RubberState
    from handeye_plants.softarm.valves import ValveSegment

    spent: dict[str, float] = {}

    def timed(name: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[name] = spent.get(name, 0.0) + time.perf_counter() - start
        return wrapper

    plant = SoftArmPlant(joints=joints)
    model = plant._model  # the benchmark looks inside the plant on purpose
    valves, robot = plant.devices.valves, plant.devices.robot
    assert valves is not None and robot is not None
    plan = ValveSegment.plan
    parts = {"exudyn solver (SolveSteps)": (model, "advance"),
             "symbolic inputs (SetValue)": (model, "set_inputs"),
             "device layer: valves": (valves, "set_pressures"),
             "device layer: encoders": (robot, "read_state")}
    ticks = round(seconds / PERIOD)
    with contextlib.ExitStack() as stack:
        for name, (owner, attribute) in parts.items():
            stack.enter_context(mock.patch.object(owner, attribute,
                                                  timed(name, getattr(owner, attribute))))
        stack.enter_context(mock.patch.object(ValveSegment, "plan", staticmethod(
            timed("valve path", plan))))
        for cls, attribute, name in ((ValveSegment, "at", "valve path"),
                                     (RubberState, "diameters", "rubber states"),
                                     (RubberState, "update", "rubber states")):
            stack.enter_context(mock.patch.object(cls, attribute,
                                                  timed(name, getattr(cls, attribute))))
        with valves, robot:
            total = drive_sine(plant, joints, ticks)
    plant.close()
    spent["rest of step() and the loop"] = total - sum(spent.values())
    return {name: round(value / ticks * 1e6, 1) for name, value in spent.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="quick correctness run")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--profile", action="store_true",
                        help="also show where a period of the 5-joint plant goes")
    args = parser.parse_args()
    seconds, baseline_seconds, repeats = (1.0, 0.2, 1) if args.short else (20.0, 3.0, 3)
    profile = period_profile(5, seconds) if args.profile or args.short else None
    rows = []
    for joints in (1, 3, 5):
        default = real_time_factor(joints, seconds, repeats)
        previous = real_time_factor(joints, seconds, repeats, integrator="RK44",
                                    integration_step=1e-3)
        python = real_time_factor(joints, baseline_seconds, repeats, force_law="python")
        if not (default > 0 and previous > 0 and python > 0):
            raise SystemExit("benchmark produced no measurement")
        rows.append({"joints": joints, "rtf_default": round(default, 1),
                     "rtf_rk44_1ms": round(previous, 1), "rtf_python_callback": round(python, 1),
                     "speedup_over_rk44_1ms": round(default / previous, 2),
                     "speedup_over_python_callback": round(default / python, 2)})
    if args.json:
        print(json.dumps({"rows": rows, "profile_us_per_period_5_joints": profile}, indent=2))
        return
    print(f"SoftArm real-time factor, {PERIOD * 1e3:.0f} ms control period, all effects on"
          + (" (short run: not a measurement)" if args.short else ""))
    print(f"{'joints':>6} {'RK67 5 ms':>10} {'RK44 1 ms':>10} {'python cb':>10} {'speed-ups':>14}")
    for row in rows:
        print(f"{row['joints']:>6} {row['rtf_default']:>9.1f}x {row['rtf_rk44_1ms']:>9.1f}x "
              f"{row['rtf_python_callback']:>9.1f}x {row['speedup_over_rk44_1ms']:>6.2f}x "
              f"{row['speedup_over_python_callback']:>6.2f}x")
    if profile:
        total = sum(profile.values())
        print(f"\nwhere a 20 ms period of the 5-joint plant goes ({total:.0f} us in all):")
        for name, value in sorted(profile.items(), key=lambda item: -item[1]):
            print(f"  {name:<30} {value:7.1f} us  {100 * value / total:5.1f} %")


if __name__ == "__main__":
    main()
