"""Environment steps per second of every registered id, and the cost of MCAP recording.

1. ``gymnasium.make(id)``, random actions, steps per second (and the real-time factor,
   a step being one control period).
2. The OSCAR positioning scenario (a camera frame every tick) run with and without
   ``recording.mcap`` in the same process, wall time of the loop: the overhead as a ratio
   (target ≤ 1.10).

    python benchmarks/gym_mcap.py           # full measurement
    python benchmarks/gym_mcap.py --short   # correctness run (CI)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from tempfile import TemporaryDirectory

import gymnasium as gym

import handeye_hal.gym.envs as envs
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def steps_per_second(env_id: str, steps: int) -> tuple[float, float]:
    env = gym.make(env_id)
    try:
        env.reset(seed=1)
        env.action_space.seed(1)
        start = time.perf_counter()
        for _ in range(steps):
            *_, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        rate = steps / (time.perf_counter() - start)
        return rate, rate * env.unwrapped.scenario.period  # type: ignore[attr-defined]
    finally:
        env.close()


def mcap_overhead(goals: int, repeats: int) -> tuple[float, float]:
    """Best wall time [s] of the positioning run without and with run.mcap."""
    best = {False: float("inf"), True: float("inf")}
    with TemporaryDirectory() as work:
        for k in range(repeats):
            for mcap in (False, True):
                scenario = load_scenario(SCENARIOS / "oscar-positioning.toml", [
                    f"task.goals={goals}", "recording.plots=false",
                    f"recording.mcap={'true' if mcap else 'false'}"])
                result = run_scenario(scenario, Path(work) / f"run-{k}-{mcap}",
                                      progress=False)
                best[mcap] = min(best[mcap], result.wall_time)
    return best[False], best[True]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    steps, goals, repeats = (20, 2, 1) if args.short else (2000, 40, 3)
    figures: dict[str, float] = {}
    for env_id in sorted(envs.SCENARIOS):
        rate, rtf = steps_per_second(env_id, steps)
        figures[f"{env_id} steps/s"], figures[f"{env_id} real-time factor"] = rate, rtf
    plain, recorded = mcap_overhead(goals, repeats)
    figures["positioning wall s"], figures["positioning with mcap wall s"] = plain, recorded
    figures["mcap overhead ratio"] = recorded / plain
    if not all(v > 0 for v in figures.values()):
        raise SystemExit(f"no measurement: {figures}")
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print("Gymnasium environments and MCAP recording"
          + (" (short run: not a measurement)" if args.short else ""))
    for env_id in sorted(envs.SCENARIOS):
        print(f"  {env_id:<28} {figures[f'{env_id} steps/s']:8.0f} steps/s "
              f"({figures[f'{env_id} real-time factor']:6.1f}× real time)")
    print(f"  OSCAR positioning, {goals} goals: {plain:.2f} s, with run.mcap {recorded:.2f} s "
          f"({figures['mcap overhead ratio']:.2f}×)")


if __name__ == "__main__":
    main()
