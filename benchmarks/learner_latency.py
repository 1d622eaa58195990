"""Control-tick latency of real-time runs with the learner inline, in a thread, in a process.

For local-network on the SoftArm (networks 7-15-1, 20 ms period) and eye-in-hand on
OSCAR (5-27-3, 40 ms), each in a real-time run (``realtime = true``) with ``learning`` =
``frozen`` (no learning at all: the baseline), ``inline``, ``thread`` and ``process``: the
median and 99th percentile of a tick's wall time (sense to record, from the manifest) and
the overruns, and the p99 of each against the baseline's. The thesis's reason to run the
learner as a process of its own (4.2.4): the tick must never wait for learning. A p99 of
a 30 s run moves by tens of per cent from run to run on a shared machine, so the modes run
in turn ``--repeats`` times and each figure is the median over the repeats.

    python benchmarks/learner_latency.py            # 3 × 30 s of each run (about 12 minutes)
    python benchmarks/learner_latency.py --short    # 2 s each (CI: correctness only)
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from tempfile import TemporaryDirectory

from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
MODES = ("frozen", "inline", "thread", "process")
CASES = {"local-network 7-15-1 (SoftArm, 20 ms)": "softarm-sine-network.toml",
         "eye-in-hand 5-27-3 (OSCAR, 40 ms)": "oscar-positioning.toml"}


def measure(scenario: str, mode: str, seconds: float) -> dict[str, float]:
    with TemporaryDirectory() as work:
        result = run_scenario(load_scenario(SCENARIOS / scenario, [
            f"duration={seconds}", f'controller.learning="{mode}"', "recording.plots=false"]),
            Path(work) / "run", realtime=True, progress=False)
        manifest = json.loads((Path(work) / "run" / "manifest.json").read_text())
    return {"median_ms": 1e3 * manifest["tick_time"]["median"],
            "p99_ms": 1e3 * manifest["tick_time"]["p99"], "overruns": result.overruns,
            "ticks": result.ticks}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each mode, in turn")
    args = parser.parse_args()
    seconds, repeats = (2.0, 1) if args.short else (30.0, args.repeats)
    table = {}
    for case, scenario in CASES.items():
        runs: dict[str, list[dict[str, float]]] = {mode: [] for mode in MODES}
        for _ in range(repeats):  # in turn, so that a slow spell of the machine hits all
            for mode in MODES:
                runs[mode].append(measure(scenario, mode, seconds))
        table[case] = {mode: {key: statistics.median(run[key] for run in rows)
                              for key in rows[0]} for mode, rows in runs.items()}
    for rows in table.values():
        for row in rows.values():
            row["p99_over_frozen"] = row["p99_ms"] / rows["frozen"]["p99_ms"]
    if args.json:
        print(json.dumps(table, indent=2))
        return
    print(f"real-time runs of {seconds:g} s, median of {repeats}" +
          (" (short run: not a measurement)" if args.short else ""))
    for case, rows in table.items():
        print(f"{case}")
        print(f"  {'learning':8s} {'median':>9s} {'p99':>9s} {'p99/frozen':>11s} "
              f"{'overruns':>9s}")
        for mode, row in rows.items():
            print(f"  {mode:8s} {row['median_ms']:7.3f}ms {row['p99_ms']:7.3f}ms "
                  f"{row['p99_over_frozen']:10.2f}x {row['overruns']:5d}/{row['ticks']}")


if __name__ == "__main__":
    main()
