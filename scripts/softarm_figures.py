"""Figures of docs/experiments.md's chapter-6 sections from the runs of a sweep.

    python scripts/softarm_figures.py slopes runs/softarm-complex-network \
        docs/img/softarm-complex-network-slopes.png
    python scripts/softarm_figures.py learning runs/softarm-adaptation \
        docs/img/softarm-adaptation-learning.png

``slopes``: the error θ − θd over the measured (last whole) period of every seed, the
slopes (wanted speed above 60 % of its peak, where ``error_slope_deg`` is taken) shaded.
``learning``: the RMS error of every period of every seed, with the scenario event marked.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from handeye_hal.plotting import save_figure
from handeye_hal.recording import load_log


def _runs(sweep: Path) -> list[tuple[str, dict[str, np.ndarray]]]:
    runs = sorted(p for p in (sweep / "runs").iterdir() if (p / "log.csv").is_file())
    if not runs:
        raise SystemExit(f"no finished runs under {sweep / 'runs'}")
    return [(p.name.split("-")[0], load_log(p)) for p in runs]


def slopes(sweep: Path, out: Path, period: float = 2 * math.pi) -> Path:
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for name, log in _runs(sweep):
        t, q, wanted = log["t"], log["q"][:, 0], log["q_ref"][:, 0]
        end = math.floor((t[-1] + 1e-9) / period) * period
        last = (t >= end - period - 1e-9) & (t < end - 1e-9)
        ax.plot(t[last] - t[last][0], np.degrees(q - wanted)[last], label=name)
    speed = np.abs(np.gradient(wanted[last], t[last]))
    steep = speed > 0.6 * speed.max()
    ax.fill_between(t[last] - t[last][0], 0, 1, where=steep, color="0.85",
                    transform=ax.get_xaxis_transform(), label="slopes")
    ax.set(xlabel="time in the measured period [s]", ylabel="θ − θd [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return save_figure(fig, out)


def learning(sweep: Path, out: Path, period: float = 2 * math.pi) -> Path:
    fig, ax = plt.subplots(figsize=(8, 3.5))
    change = None
    for name, log in _runs(sweep):
        t = log["t"]
        error = np.degrees(log["q"][:, 0] - log["q_ref"][:, 0])
        index = np.floor(t / period + 1e-9).astype(int)
        periods = np.arange(math.floor((t[-1] + 1e-9) / period))
        ax.semilogy(periods, [np.sqrt(np.mean(error[index == k] ** 2)) for k in periods],
                    marker=".", label=name)
        if "events" in log and np.any(log["events"] > 0):
            change = t[np.argmax(log["events"] > 0)] / period
    if change is not None:
        ax.axvline(change, color="k", linestyle="--", label="payload change")
    ax.set(xlabel="period", ylabel="RMS error [deg]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize="small")
    return save_figure(fig, out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("figure", choices=["slopes", "learning"])
    parser.add_argument("sweep", type=Path, help="output directory of `handeye sweep`")
    parser.add_argument("out", type=Path, help="PNG to write")
    args = parser.parse_args()
    print({"slopes": slopes, "learning": learning}[args.figure](args.sweep, args.out))


if __name__ == "__main__":
    main()
