"""A rig served over loopback: its cost against the in-process run, and its round trips.

1. Wall time of the SoftArm PID scenario (lock-step) with the plant served by
   ``handeye rig serve`` in another process, against the in-process scenario, measured in
   the same run (best of ``repeats``, interleaved); the two logs must be identical.
2. Round-trip times for a 1- and a 5-joint SoftArm: a state's round trip (sensing every
   device, nothing stepped: the transport and the encoding) and the lock-step tick's two
   requests (the plant's step with the next sensing, the commands with the truth), median
   and p99.

Target (issue 29): ≤ 1.3× the in-process wall time; p99 < 1 ms for a 5-joint state.

    python benchmarks/remote_rig.py            # 31.4 s simulated, three repeats
    python benchmarks/remote_rig.py --short    # 2 s, one repeat: correctness only (CI)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np

from handeye_hal.recording import load_log
from handeye_hal.remote.client import RemotePlant
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SCENARIO = SCENARIOS / "softarm-sine-pid.toml"


@contextmanager
def rig_server(*overrides: str) -> Iterator[str]:
    """``handeye rig serve`` of the PID scenario's plant on a free loopback port."""
    args = [arg for item in overrides for arg in ("--set", item)]
    server = subprocess.Popen([sys.executable, "-m", "handeye_hal.cli", "rig", "serve",
                               str(SCENARIO), "--endpoint", "tcp://127.0.0.1:0", *args],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = server.stdout.readline() if server.stdout else ""
        if not line.startswith("serving plant"):
            raise SystemExit(f"the rig server did not start: {line!r}")
        yield line.split()[-1]
    finally:
        server.terminate()
        server.wait(timeout=10)
        if server.stdout:
            server.stdout.close()


def scenario_ratio(duration: float, repeats: int) -> dict[str, float]:
    overrides = [f"duration={duration}", "recording.plots=false"]
    local, served = [], []
    with TemporaryDirectory() as work, rig_server() as endpoint:
        remote = [*overrides, f'plant = {{ name = "remote", endpoint = "{endpoint}" }}']
        for k in range(repeats):
            start = time.perf_counter()
            a = run_scenario(load_scenario(SCENARIO, overrides), Path(work) / f"local{k}",
                             progress=False)
            local.append(time.perf_counter() - start)
            start = time.perf_counter()
            b = run_scenario(load_scenario(SCENARIO, remote), Path(work) / f"remote{k}",
                             progress=False)
            served.append(time.perf_counter() - start)
            first, second = load_log(a.directory), load_log(b.directory)
            if any(not np.array_equal(first[name], second[name], equal_nan=True)
                   for name in first):
                raise SystemExit("the served run differs from the in-process run")
        ticks = a.ticks
    best_local, best_served = min(local), min(served)
    return {"in_process_s": best_local, "served_s": best_served,
            "ratio": best_served / best_local,
            "added_per_tick_ms": 1e3 * (best_served - best_local) / ticks}


def round_trips(joints: int, ticks: int) -> dict[str, float]:
    """Round trips on a served SoftArm of ``joints`` joints [ms]."""
    with rig_server(f"plant.joints={joints}") as endpoint:
        plant = RemotePlant(endpoint=endpoint)
        try:
            plant.reset(1)
            valves, robot = plant.devices.valves, plant.devices.robot
            assert valves is not None and robot is not None
            valves.activate()
            robot.activate()
            link = plant._link
            middle = np.full(valves.n_channels, 2.2e5)
            state, tick = [], []
            for k in range(ticks):
                before = len(link.round_trips)
                robot.read_state()  # the step queued last tick goes with this sensing
                valves.set_pressures(middle * (1 + 0.1 * np.sin(0.05 * k)))
                plant.truth()  # the commands go with the truth
                tick += link.round_trips[before:]
                plant.step(0.02)
            for _ in range(ticks):  # a state alone: nothing queued, nothing stepped
                before = len(link.round_trips)
                plant._sensed = None
                robot.read_state()
                state += link.round_trips[before:]
        finally:
            for device in plant.devices.present().values():
                device.close()
            plant.close()
    state_ms, tick_ms = np.array(state) * 1e3, np.array(tick[2:]) * 1e3
    return {"joints": joints, "state_median_ms": float(np.median(state_ms)),
            "state_p99_ms": float(np.percentile(state_ms, 99)),
            "tick_median_ms": float(np.median(tick_ms)),
            "tick_p99_ms": float(np.percentile(tick_ms, 99))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    duration, repeats, ticks = (2.0, 1, 200) if args.short else (31.41592653589793, 3, 3000)
    s = scenario_ratio(duration, repeats)
    trips = [round_trips(j, ticks) for j in (1, 5)]
    if args.json:
        print(json.dumps({"scenario": s, "round_trips": trips}, indent=2))
        return
    print(f"SoftArm PID scenario, {duration:g} s simulated, lock-step over loopback"
          + (" (short run: not a measurement)" if args.short else ""))
    print(f"  in-process {s['in_process_s']:.2f} s, served {s['served_s']:.2f} s: ratio "
          f"{s['ratio']:.2f}x (target <= 1.3x), {s['added_per_tick_ms']:.3f} ms added a tick")
    for r in trips:
        print(f"  {r['joints']} joint(s): a state's round trip median "
              f"{r['state_median_ms']:.3f} ms, p99 {r['state_p99_ms']:.3f} ms (target < 1 "
              f"ms); a tick's requests (with the plant's step) median "
              f"{r['tick_median_ms']:.3f} ms, p99 {r['tick_p99_ms']:.3f} ms")


if __name__ == "__main__":
    main()
