"""Wall time of a 60 s SoftArm simulation through the FMU (fmpy) against the plant in-process.

Both runs: one joint, 20 ms communication/control period, the same pressure programme,
the FMU sub-stepping as it always does (10 ms). The in-process run is the baseline,
measured in the same run; the ratio is FMU time / in-process time, best of three, with
every output recorded (fmpy's default) and with one.

    python benchmarks/fmu_overhead.py            # 60 s simulated
    python benchmarks/fmu_overhead.py --short    # 2 s, correctness only (CI)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

from handeye_plants.softarm import SoftArmPlant
from handeye_plants.softarm.fmu import MAX_SUBSTEP, export_fmu

STEP = 0.02


def programme(duration: float) -> np.ndarray:
    t = np.round(np.arange(0.0, duration + STEP / 2, STEP), 9)
    dp = 1.2e5 * np.sin(t)
    return np.array(list(zip(t, 2.2e5 + dp / 2, 2.2e5 - dp / 2, strict=True)),
                    dtype=[("time", float), ("j2.agonist.p_set", float),
                           ("j2.antagonist.p_set", float)])


def in_process(table: np.ndarray) -> tuple[float, float]:
    plant = SoftArmPlant(joints=1)
    steps = max(1, int(np.ceil(STEP / MAX_SUBSTEP - 1e-9)))
    start = time.perf_counter()
    for row in table[:-1]:
        plant.command_pressures(np.array([row[1], row[2]]))
        for _ in range(steps):
            plant.step(STEP / steps)
    wall = time.perf_counter() - start
    theta = float(plant.truth()["q"][0])
    plant.close()
    return wall, theta


def through_fmu(fmu: Path, table: np.ndarray, duration: float,
                outputs: list[str] | None = None) -> tuple[float, float]:
    """Wall time [s] and final j2 angle [rad]; every output recorded unless ``outputs``."""
    start = time.perf_counter()
    result = simulate_fmu(str(fmu), stop_time=duration, step_size=STEP, output_interval=STEP,
                          input=table, output=outputs)
    return time.perf_counter() - start, float(result["j2.theta"][-1])


CHILD_ATTEMPTS = 3


def in_child(fmu: Path, duration: float, output: str, crashes: list[str]) -> tuple[float, float]:
    """:func:`through_fmu` in a fresh interpreter. Several pythonfmu instances in one
    process, followed by an exudyn plant, corrupted the heap at interpreter exit here
    (pythonfmu 0.7 releases interpreter objects it does not own, issue #228): one FMU run
    per process, as a command-line fmpy user has it. The child leaves without finalising
    its interpreter; a child that still dies by a signal (once in 30-odd CI runs: glibc's
    "corrupted double-linked list", not reproduced in 130 runs here) is run again, at most
    ``CHILD_ATTEMPTS`` times, and each crash is appended to ``crashes`` and reported."""
    for _ in range(CHILD_ATTEMPTS):
        result = subprocess.run([sys.executable, "-X", "faulthandler", __file__, "--child",
                                 str(fmu), str(duration), output],
                                capture_output=True, text=True, check=False)
        if result.returncode == 0:
            wall, theta = json.loads(result.stdout.strip().splitlines()[-1])
            return float(wall), float(theta)
        if result.returncode > 0:  # an error of ours or fmpy's, not a crash: never retried
            break
        crashes.append(f"signal {-result.returncode}: {result.stderr.strip()[-300:]}")
    raise SystemExit(f"the FMU run failed ({result.returncode}): {result.stderr[-2000:]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--child", nargs=3, metavar=("FMU", "SECONDS", "OUTPUT"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:  # one FMU run in this process; see in_child
        fmu, seconds, output = args.child
        wall, theta = through_fmu(Path(fmu), programme(float(seconds)), float(seconds),
                                  None if output == "all" else [output])
        print(json.dumps([wall, theta]), flush=True)
        os._exit(0)  # skip interpreter finalisation, where pythonfmu 0.7 frees what it does not own
    duration, repeats = (2.0, 1) if args.short else (60.0, 3)
    table = programme(duration)
    with tempfile.TemporaryDirectory() as work:  # best of ``repeats``, interleaved
        fmu = export_fmu(joints=1, output=Path(work) / "SoftArm.fmu")
        crashes: list[str] = []
        runs = [(in_child(fmu, duration, "all", crashes),
                 in_child(fmu, duration, "j2.theta", crashes),
                 in_process(table)) for _ in range(repeats)]
    (fmu_wall, fmu_theta), (one_wall, one_theta), (base_wall, base_theta) = (
        min(run[k] for run in runs) for k in range(3))
    for theta in (fmu_theta, one_theta):
        if abs(theta - base_theta) > 1e-9:
            raise SystemExit(f"FMU and in-process runs disagree: {theta} vs {base_theta} rad")
    figures = {"simulated_s": duration, "in_process_wall_s": round(base_wall, 3),
               "fmu_wall_s": round(fmu_wall, 3), "ratio": round(fmu_wall / base_wall, 2),
               "fmu_one_output_wall_s": round(one_wall, 3),
               "ratio_one_output": round(one_wall / base_wall, 2),
               "fmu_child_crashes": len(crashes)}
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"SoftArm, 1 joint, {duration:g} s simulated at {STEP * 1e3:.0f} ms steps"
          + (" (short run: not a measurement)" if args.short else ""))
    print(f"  in-process {base_wall:7.3f} s   through fmpy {fmu_wall:7.3f} s   "
          f"ratio {fmu_wall / base_wall:.2f}x (every output recorded)")
    print(f"  {'':26}through fmpy {one_wall:7.3f} s   ratio {one_wall / base_wall:.2f}x "
          "(j2.theta recorded)")
    for crash in crashes:
        print(f"  an FMU child crashed and was run again ({crash})")


if __name__ == "__main__":
    main()
