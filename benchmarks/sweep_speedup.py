"""Speed-up of ``handeye sweep`` with 1 and 2 local workers, and its per-run overhead.

The same runs (the SoftArm PID scenario, a few seconds each) three ways in one process's
session: in a plain loop of ``run_scenario``; as a sweep on an embedded cluster of one
worker; and of two. Prints the speed-up of two workers over one (target ≥ 1.8× on two
cores) and the engine's overhead per run against the plain loop (target ≤ 5 %).

Each way first does one short untimed run per worker (the loop: one in its process), so
the timed runs compare steady states; what that first run costs, the one-off start of a
worker's run process and its imports, is printed beside them.

    python benchmarks/sweep_speedup.py            # 8 runs of 300 s simulated (≈ 6 s each)
    python benchmarks/sweep_speedup.py --short    # 2 runs of 2 s (CI: correctness only)
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import time
from collections.abc import Iterable
from pathlib import Path
from tempfile import TemporaryDirectory

from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario
from handeye_hal.sweep.engine import run_sweep, sweep_client
from handeye_hal.sweep.spec import SweepSpec, load_sweep

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "softarm-sine-pid.toml"


def sweep(work: Path, name: str, seeds: Iterable[int], duration: float) -> SweepSpec:
    """A sweep of the SoftArm PID scenario over ``seeds``, ``duration`` s each."""
    path = work / f"{name}.toml"
    path.write_text(f'scenario = "{SCENARIO}"\nseeds = {list(seeds)}\n[set]\n'
                    f'"duration" = {duration}\n"recording.plots" = false\n')
    return load_sweep(path, out=work / name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    runs, duration = (2, 2.0) if args.short else (8, 300.0)
    seeds = list(range(1, runs + 1))
    settings = [f"duration={duration}", "recording.plots=false"]
    figures: dict[str, float] = {}
    with TemporaryDirectory() as work:
        start = time.perf_counter()
        run_scenario(load_scenario(SCENARIO, ["duration=2.0", "recording.plots=false"]),
                     Path(work) / "loop" / "warm-up", progress=False)
        figures["loop_warm_up_s"] = time.perf_counter() - start
        start = time.perf_counter()
        for seed in seeds:
            run_scenario(load_scenario(SCENARIO, settings, seed=seed),
                         Path(work) / "loop" / str(seed), progress=False)
        figures["loop_s"] = time.perf_counter() - start
        for workers in (1, 2):
            with sweep_client(workers=workers) as client:  # cluster start not counted
                connect = functools.partial(contextlib.nullcontext, client)
                warm_up = sweep(Path(work), f"warm-up{workers}", range(101, 101 + workers),
                                2.0)
                start = time.perf_counter()
                run_sweep(warm_up, connect, progress=False)
                figures[f"sweep_{workers}_workers_warm_up_s"] = time.perf_counter() - start
                start = time.perf_counter()
                results = run_sweep(sweep(Path(work), f"sweep{workers}", seeds, duration),
                                    connect, progress=False)
                figures[f"sweep_{workers}_workers_s"] = time.perf_counter() - start
            if any(row["status"] != "completed" for _, row in results):
                raise SystemExit(f"a run of the {workers}-worker sweep failed: {results}")
    figures["speedup_2_over_1"] = figures["sweep_1_workers_s"] / figures["sweep_2_workers_s"]
    figures["overhead_per_run"] = figures["sweep_1_workers_s"] / figures["loop_s"] - 1.0
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"{runs} runs of {duration:g} s simulated" + (" (short run: not a measurement)"
                                                       if args.short else ""))
    print(f"  plain loop {figures['loop_s']:7.2f} s;  sweep, 1 worker "
          f"{figures['sweep_1_workers_s']:7.2f} s;  2 workers "
          f"{figures['sweep_2_workers_s']:7.2f} s")
    print(f"  speed-up of 2 workers over 1: {figures['speedup_2_over_1']:.2f}x;  engine "
          f"overhead per run against the loop: {100 * figures['overhead_per_run']:+.1f} %")
    print(f"  first (untimed) run of 2 s: loop {figures['loop_warm_up_s']:.2f} s;  sweep, "
          f"1 worker {figures['sweep_1_workers_warm_up_s']:.2f} s;  2 workers "
          f"{figures['sweep_2_workers_warm_up_s']:.2f} s (the run processes' start)")


if __name__ == "__main__":
    main()
