"""PNG plots of a run: what happened next to what was wanted.

Uses matplotlib's non-interactive Agg backend, so plots work on machines without a screen.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["plot_standard", "time_plot", "xy_plot"]


def time_plot(
    path: Path,
    t: FloatArray,
    panels: Sequence[tuple[str, Sequence[tuple[str, FloatArray]]]],
    *,
    title: str,
    xlabel: str = "time [s]",
) -> Path:
    """Write stacked panels sharing the time axis.

    Parameters
    ----------
    panels : sequence of (ylabel, [(label, y), ...])
        One panel per entry; each ``y`` has the shape of ``t``.
    """
    fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                             figsize=(8, 2.4 * len(panels) + 0.6))
    for ax, (ylabel, series) in zip(axes[:, 0], panels, strict=True):
        for label, y in series:
            style = "--" if label.startswith(("wanted", "reference", "set-point")) else "-"
            ax.plot(t, y, style, label=label, linewidth=1.2)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    axes[-1, 0].set_xlabel(xlabel)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def xy_plot(
    path: Path,
    series: Sequence[tuple[str, FloatArray, FloatArray]],
    *,
    title: str,
    xlabel: str,
    ylabel: str,
    equal: bool = False,
    diagonal: bool = False,
) -> Path:
    """Write y against x for each (label, x, y); ``diagonal`` adds the y = x line.

    Short series (up to 50 points, e.g. a few images or a single goal) get markers.
    """
    fig, ax = plt.subplots(figsize=(6, 5.5))
    for label, x, y in series:
        marker = ("o" if np.size(x) == 1 else ".") if np.size(x) <= 50 else None
        ax.plot(x, y, label=label, linewidth=1.0, marker=marker)
    if diagonal and series:
        lo = min(float(np.nanmin(s[1])) for s in series)
        hi = max(float(np.nanmax(s[1])) for s in series)
        ax.plot([lo, hi], [lo, hi], "k:", linewidth=0.8, label="ideal")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if equal:
        ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_standard(log: Mapping[str, FloatArray], directory: Path, title: str) -> list[Path]:
    """Plot every joint against its reference, and every pressure against its set-point.

    Columns follow the runner's naming: ``q.<joint>``, ``q_ref.<joint>``, ``p.<channel>``,
    ``p_cmd.<channel>``. Angles are shown in degrees.
    """
    if "t" not in log or log["t"].size == 0:
        return []
    t = log["t"]
    written = []
    joints = [c[2:] for c in log if c.startswith("q.")]
    if joints:
        panels = []
        for joint in joints:
            series = [("realised", np.degrees(log[f"q.{joint}"]))]
            if f"q_ref.{joint}" in log:
                series.insert(0, ("wanted", np.degrees(log[f"q_ref.{joint}"])))
            panels.append((f"{joint} [deg]", series))
        written.append(time_plot(directory / "joints.png", t, panels, title=f"{title}: joints"))
    channels = [c[2:] for c in log if c.startswith("p.")]
    if channels:
        panels = []
        for channel in channels:
            series = [("measured", log[f"p.{channel}"] / 1e3)]
            if f"p_cmd.{channel}" in log:
                series.insert(0, ("set-point", log[f"p_cmd.{channel}"] / 1e3))
            panels.append((f"{channel} [kPa]", series))
        written.append(
            time_plot(directory / "pressures.png", t, panels, title=f"{title}: pressures")
        )
    return written
