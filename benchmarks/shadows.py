"""What a shadow costs: OSCAR positioning with and without an ideal OSCAR beside it.

Both runs of ``scenarios/oscar-positioning-shadow.toml`` (without its shadow: ``shadows=[]``)
in the same run, best of ``repeats``, interleaved. The shadow is sensed, perceived (its
camera's blob), commanded and stepped every tick like the primary, so twice the plant and
perception work is the expected cost. Target (issue 29): two OSCARs ≤ 2.1× one.

    python benchmarks/shadows.py            # 60 s simulated, three repeats
    python benchmarks/shadows.py --short    # 4 s, one repeat: correctness only (CI)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from tempfile import TemporaryDirectory

from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "oscar-positioning-shadow.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    duration, repeats = (4.0, 1) if args.short else (60.0, 3)
    base = [f"duration={duration}", "task.goals=100", "task.last=5", "recording.plots=false"]
    walls: dict[str, list[float]] = {"one": [], "two": []}
    with TemporaryDirectory() as work:
        for k in range(repeats):
            for key, extra in (("one", ["shadows=[]"]), ("two", [])):
                start = time.perf_counter()
                result = run_scenario(load_scenario(SCENARIO, [*base, *extra]),
                                      Path(work) / f"{key}{k}", progress=False)
                walls[key].append(time.perf_counter() - start)
                if key == "two" and "shadow_ideal_q_rms" not in result.metrics:
                    raise SystemExit("the shadowed run reports no divergence")
    one, two = min(walls["one"]), min(walls["two"])
    figures = {"simulated_s": duration, "one_rig_s": round(one, 3), "two_rigs_s": round(two, 3),
               "ratio": round(two / one, 3)}
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"OSCAR positioning, {duration:g} s simulated"
          + (" (short run: not a measurement)" if args.short else ""))
    print(f"  one rig {one:.2f} s, with an ideal OSCAR beside it {two:.2f} s: ratio "
          f"{two / one:.2f}x (target <= 2.1x)")


if __name__ == "__main__":
    main()
