"""PNG plots of a run: what happened next to what was wanted.

Figures are built with matplotlib's object-oriented API (:class:`matplotlib.figure.Figure`
drawn by the Agg canvas), so plots work on machines without a screen and the process-wide
backend of a program that imports handeye-hal is never touched.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from handeye_hal.arrays import FloatArray
from handeye_hal.runlog import RunLog

__all__ = ["plot_standard", "save_figure", "time_plot", "xy_plot"]


def time_plot(
    path: Path,
    t: FloatArray,
    panels: Sequence[tuple[str, Sequence[tuple[str, FloatArray]]]],
    *,
    title: str,
    xlabel: str = "time [s]",
    log_panels: Sequence[int] = (),
) -> Path:
    """Write stacked panels sharing the time axis.

    Parameters
    ----------
    panels : sequence of (ylabel, [(label, y), ...])
        One panel per entry; each ``y`` has the shape of ``t``.
    log_panels : sequence of int
        Indices of the panels drawn with a logarithmic y axis.
    """
    fig = Figure(figsize=(8, 2.4 * len(panels) + 0.6))
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)
    for index, (ax, (ylabel, series)) in enumerate(zip(axes[:, 0], panels, strict=True)):
        if index in log_panels:
            ax.set_yscale("log")
        for label, y in series:
            style = "--" if label.startswith(("wanted", "reference", "set-point")) else "-"
            ax.plot(t, y, style, label=label, linewidth=1.2)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    axes[-1, 0].set_xlabel(xlabel)
    fig.suptitle(title)
    return save_figure(fig, path)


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
    fig = Figure(figsize=(6, 5.5))
    ax = fig.subplots()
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
    return save_figure(fig, path)


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as a PNG at ``path`` (creating its directory); return ``path``."""
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig).print_png(str(path))
    return path


def plot_standard(log: RunLog, directory: Path, title: str) -> list[Path]:
    """Plot every joint against its reference, and every pressure against its set-point.

    Reads the runner's signals ``q``, ``q_ref``, ``p`` and ``p_cmd``; angles in degrees.
    """
    if "t" not in log or log.rows == 0:
        return []
    t = log["t"]
    written = []
    if "q" in log:
        signal = log.signal("q")
        q, q_ref = log["q"], log["q_ref"]
        units = signal.unit.split(",")
        units = units * q.shape[1] if len(units) == 1 else units
        panels = []
        for j, joint in enumerate(signal.labels):
            scale = 180 / np.pi if units[j] == "rad" else 1.0
            series = [("realised", scale * q[:, j])]
            if np.any(np.isfinite(q_ref[:, j])):
                series.insert(0, ("wanted", scale * q_ref[:, j]))
            label = "deg" if units[j] == "rad" else units[j]
            panels.append((f"{joint} [{label}]", series))
        written.append(time_plot(directory / "joints.png", t, panels, title=f"{title}: joints"))
    if "p" in log:
        p, p_cmd = log["p"], log["p_cmd"]
        panels = []
        for c, channel in enumerate(log.signal("p").labels):
            series = [("measured", p[:, c] / 1e3)]
            if np.any(np.isfinite(p_cmd[:, c])):
                series.insert(0, ("set-point", p_cmd[:, c] / 1e3))
            panels.append((f"{channel} [kPa]", series))
        written.append(
            time_plot(directory / "pressures.png", t, panels, title=f"{title}: pressures")
        )
    return written
