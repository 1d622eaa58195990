"""Thesis Table 2.1: how often each minimiser reaches a global minimum, and how fast.

Problems (section 2.4): XOR with 2 hidden units; sin(x)·cos(2x) with 10 hidden units and
20 samples over [0, 2π]; tan(x) with 5 hidden units and 20 samples over [0, π]. Success:
summed squared error below 0.025 per pattern within the evaluation budget. Every method
starts from the same random weights in each trial.

    python benchmarks/optimizers_table.py                 # 100 trials per cell
    python benchmarks/optimizers_table.py --trials 10000 --dask   # the thesis's count,
                                                          # on every core (≈ 1 h 40 min on 2 cores)
    python benchmarks/optimizers_table.py --short         # CI: a few trials

With ``--dask`` the trials run in chunks on the sweep engine's cluster (an embedded
LocalCluster, or ``--scheduler tcp://HOST:PORT``); the table is the same as in one
process (every trial's start depends on the seed and its number only).

The thesis's figures are printed beside ours. Its table is badly OCR'd; the success rates
below are our reading of it, checked against the text (e.g. "dfp ... only reaches a
minimum in 35% of the cases" on sin(x)cos(2x), "cg ... always"; "steepest descent and
error back-propagation never reached a global minimum" on tan(x)). Mean evaluations are
given in the text for XOR only.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import numpy as np

from handeye_controllers.learning import METHODS, Network, minimize
from handeye_hal.sweep.engine import map_tasks, sweep_client

THESIS_SUCCESS = {  # percent, (XOR, sin(x)cos(2x), tan(x)); None: not legible
    "bp": (91.3, 15.0, 0.0),
    "sd": (38.0, 90.0, 0.0),
    "fr": (81.5, 4.5, 49.5),
    "bfgs": (34.1, 35.7, 40.0),  # the thesis's quasi-Newton is DFP
    "cg": (82.1, 100.0, 85.4),
}
THESIS_XOR_EVALUATIONS = {"bp": 332.0, "sd": 3661.7, "fr": 523.0, "bfgs": 2141.1, "cg": 79.2}


def problems() -> dict[str, tuple[Network, np.ndarray, np.ndarray]]:
    xor_x = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=float)
    xor_y = np.array([[0], [1], [1], [0]], dtype=float)
    sin_x = np.linspace(0, 2 * math.pi, 20)[:, None]
    tan_x = np.linspace(0, math.pi, 20)[:, None]
    return {
        "XOR": (Network(2, 2, 1), xor_x, xor_y),
        "sin(x)cos(2x)": (Network(1, 10, 1), sin_x, np.sin(sin_x) * np.cos(2 * sin_x)),
        "tan(x)": (Network(1, 5, 1), tan_x, np.tan(tan_x)),
    }


def trial_chunk(name: str, method: str, first: int, count: int, budget: int,
                seed: int) -> list[float]:
    """Evaluations to reach the target of trials ``first`` … ``first + count − 1`` of one
    cell (NaN for a trial that did not within the budget)."""
    net, x, y = problems()[name]
    target = 0.025 * len(x)

    def objective(w: np.ndarray) -> tuple[float, np.ndarray]:
        return net.error_and_gradient(w, x, y)

    out = []
    for t in range(first, first + count):
        w0 = net.initial_weights(np.random.default_rng([seed, t]), scale=2.0)
        result = minimize(objective, w0, method, target=target, max_evaluations=budget)
        out.append(float(result.evaluations) if result.reached_target else math.nan)
    return out


def run(trials: int, budget: int, seed: int, client: Any = None, chunk: int = 250
        ) -> dict[str, dict[str, dict[str, float]]]:
    """The table; with a Dask ``client``, its cells' trials in chunks on the cluster."""
    cells = [(name, method) for name in problems() for method in METHODS]
    items = [(name, method, first, min(chunk, trials - first), budget, seed)
             for name, method in cells for first in range(0, trials, chunk)]
    if client is None:
        results = [trial_chunk(*item) for item in items]
    else:
        results = map_tasks(trial_chunk, items, client, desc="trials")
    collected: dict[tuple[str, str], list[float]] = {cell: [] for cell in cells}
    for (name, method, *_), evaluations in zip(items, results, strict=True):
        collected[name, method] += evaluations
    table: dict[str, dict[str, dict[str, float]]] = {}
    for (name, method), evaluations in collected.items():
        won = np.array(evaluations)[np.isfinite(evaluations)]
        table.setdefault(name, {})[method] = {
            "success_percent": 100.0 * won.size / trials,
            "mean_evaluations": float(won.mean()) if won.size else math.nan}
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description="Reproduce thesis Table 2.1")
    parser.add_argument("--trials", type=int, default=100, help="random starts per cell")
    parser.add_argument("--budget", type=int, default=5000,
                        help="largest number of evaluations per trial")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--short", action="store_true", help="3 trials, 500 evaluations")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--dask", action="store_true",
                        help="run the trials on a Dask cluster (the sweep engine's)")
    parser.add_argument("--scheduler", help="with --dask: an existing scheduler's address")
    parser.add_argument("--workers", type=int, help="with --dask: local worker processes")
    args = parser.parse_args()
    trials, budget = (3, 500) if args.short else (args.trials, args.budget)
    start = time.perf_counter()
    if args.dask:
        with sweep_client(args.scheduler, args.workers) as client:
            table = run(trials, budget, args.seed, client)
    else:
        table = run(trials, budget, args.seed)
    if args.json:
        print(json.dumps(table, indent=2))
        return
    print(f"Table 2.1: success [%] (mean evaluations of the successful runs); {trials} "
          f"trials, budget {budget} evaluations, {time.perf_counter() - start:.0f} s")
    header = f"{'':6}" + "".join(f"{name:>30}" for name in table)
    print(header)
    for method in METHODS:
        cells = []
        for column, name in enumerate(table):
            ours = table[name][method]
            thesis = THESIS_SUCCESS[method][column]
            evals = f"({ours['mean_evaluations']:.0f})" if not math.isnan(
                ours["mean_evaluations"]) else "(-)"
            cells.append(f"{ours['success_percent']:5.1f} {evals:>7} | thesis {thesis:5.1f}")
        print(f"{method:6}" + "".join(f"{c:>30}" for c in cells))
    print("thesis mean evaluations on XOR: " + ", ".join(
        f"{m} {v}" for m, v in THESIS_XOR_EVALUATIONS.items()))


if __name__ == "__main__":
    main()
