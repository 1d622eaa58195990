"""A sweep's results: the tidy table, the summary per grid point, the plots.

``results.csv`` has one row per run: the grid values, the seed, every metric, the wall
time, the status and error, and the run directory. ``summary.md`` has one row per grid
point and metric: mean, standard deviation and the 95 % confidence interval of the mean
(Student's t) over the seeds. ``plots/<parameter>.png`` shows every metric against each
swept parameter, the mean with its 95 % interval as error bars.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from handeye_hal.sweep.spec import Point, SweepSpec

__all__ = ["Summary", "classify", "summarise", "write_report"]

_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201,
         2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069,
         2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)
"""Two-sided 95 % quantiles of Student's t for 1 … 30 degrees of freedom."""


def t975(dof: int) -> float:
    """The 97.5 % quantile of Student's t with ``dof`` degrees of freedom (1.96 beyond 30)."""
    return _T975[dof - 1] if 1 <= dof <= len(_T975) else 1.96


Summary = tuple[dict[str, Any], str, int, float, float, float]
"""(grid values, metric, n, mean, standard deviation, half width of the 95 % interval)."""


def classify(spec: SweepSpec, results: Sequence[tuple[Point, dict[str, Any]]]
             ) -> list[tuple[Point, dict[str, Any]]]:
    """The rows with every completed run beyond a bound of ``spec.diverged`` marked
    ``"diverged"`` (with the metric and bound in its ``error``)."""
    out = []
    for point, row in results:
        if row.get("status") == "completed" and spec.diverged:
            metrics = row.get("metrics", {})
            beyond = [f"{m} = {metrics.get(m)} beyond {bound:g}"
                      for m, bound in spec.diverged.items()
                      if m in metrics and not (_finite(metrics[m]) and metrics[m] <= bound)]
            if beyond:
                row = {**row, "status": "diverged", "error": "; ".join(beyond)}
        out.append((point, row))
    return out


def summarise(results: Sequence[tuple[Point, dict[str, Any]]]) -> list[Summary]:
    """Mean, spread and 95 % interval of every metric per grid point (completed runs;
    diverged ones are counted apart, :func:`classify`)."""
    groups: dict[tuple[Any, ...], list[dict[str, float]]] = {}
    values_of: dict[tuple[Any, ...], dict[str, Any]] = {}
    for point, row in results:
        key = tuple((k, repr(v)) for k, v in point.values.items())
        values_of[key] = dict(point.values)
        if row.get("status") == "completed":
            groups.setdefault(key, []).append(row.get("metrics", {}))
    out: list[Summary] = []
    for key, rows in groups.items():
        for metric in sorted({m for r in rows for m in r}):
            xs = np.array([r[metric] for r in rows if _finite(r.get(metric))], dtype=float)
            if xs.size == 0:
                out.append((values_of[key], metric, 0, math.nan, math.nan, math.nan))
                continue
            sd = float(np.std(xs, ddof=1)) if xs.size > 1 else math.nan
            half = t975(xs.size - 1) * sd / math.sqrt(xs.size) if xs.size > 1 else math.nan
            out.append((values_of[key], metric, int(xs.size), float(np.mean(xs)), sd, half))
    return out


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def write_report(spec: SweepSpec, results: Sequence[tuple[Point, dict[str, Any]]]
                 ) -> list[Path]:
    """Write ``results.csv``, ``summary.md`` and ``plots/``; return their paths."""
    results = classify(spec, results)
    spec.out.mkdir(parents=True, exist_ok=True)
    written = [_table(spec, results)]
    summary = summarise(results)
    written.append(_markdown(spec, summary, results))
    written += _plots(spec, summary)
    return written


def _table(spec: SweepSpec, results: Sequence[tuple[Point, dict[str, Any]]]) -> Path:
    metrics = sorted({m for _, row in results for m in row.get("metrics", {})})
    path = spec.out / "results.csv"
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow([*spec.parameters, "seed", *metrics, "wall_time_s", "status",
                         "error", "directory"])
        for point, row in results:
            values = row.get("metrics", {})
            writer.writerow([*(point.values[p] for p in spec.parameters), point.seed,
                             *(_cell(values.get(m)) for m in metrics),
                             _cell(row.get("wall_time")), row.get("status", ""),
                             row.get("error", ""), f"runs/{point.name}"])
    return path


def _cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def _markdown(spec: SweepSpec, summary: list[Summary],
              results: Sequence[tuple[Point, dict[str, Any]]]) -> Path:
    done = sum(row.get("status") == "completed" for _, row in results)
    diverged = sum(row.get("status") == "diverged" for _, row in results)
    bounds = ", ".join(f"`{m}` > {b:g}" for m, b in spec.diverged.items())
    apart = f"; {diverged} diverged ({bounds}), kept out of the statistics" if bounds else ""
    lines = [f"# Sweep of {spec.scenario.name}", "",
             f"{len(results)} runs, {done} completed{apart}; seeds {list(spec.seeds)}; mean ± "
             "standard deviation, [95 % interval of the mean], over the seeds.", "",
             "| " + " | ".join([*spec.parameters, "metric", "n", "mean", "sd", "95 % interval"])
             + " |", "|" + " --- |" * (len(spec.parameters) + 5)]
    for values, metric, n, mean, sd, half in summary:
        interval = f"[{mean - half:.4g}, {mean + half:.4g}]" if math.isfinite(half) else "–"
        cells = [*(str(values[p]) for p in spec.parameters), f"`{metric}`", str(n),
                 f"{mean:.4g}", f"{sd:.2g}" if math.isfinite(sd) else "–", interval]
        lines.append("| " + " | ".join(cells) + " |")
    failed = [(p, r) for p, r in results if r.get("status") != "completed"]
    if failed:
        lines += ["", "Runs that did not complete:", ""]
        lines += [f"- `{p.name}`: {r.get('status')} {r.get('error', '')}" for p, r in failed]
    path = spec.out / "summary.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _plots(spec: SweepSpec, summary: list[Summary]) -> list[Path]:
    """One figure per swept parameter: a panel per metric, mean ± 95 % interval."""
    written = []
    metrics = sorted({s[1] for s in summary})
    for parameter in spec.parameters:
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool)
                      for v in spec.grid[parameter])
        cols = min(4, len(metrics)) or 1
        rows = math.ceil(len(metrics) / cols) or 1
        fig = Figure(figsize=(3.2 * cols, 2.6 * rows + 0.5))
        axes = fig.subplots(rows, cols, squeeze=False)
        for ax, metric in zip(axes.flat, metrics, strict=False):
            entries = [s for s in summary if s[1] == metric and math.isfinite(s[3])]
            others = [p for p in spec.parameters if p != parameter]
            for label in sorted({tuple(str(e[0][p]) for p in others) for e in entries}):
                chosen = [e for e in entries
                          if tuple(str(e[0][p]) for p in others) == label]
                xs = [e[0][parameter] if numeric else str(e[0][parameter]) for e in chosen]
                ys = [e[3] for e in chosen]
                errors = [e[5] if math.isfinite(e[5]) else 0.0 for e in chosen]
                ax.errorbar(xs, ys, yerr=errors, marker="o", capsize=3,
                            label=", ".join(label) or None)
            ax.set_title(metric, fontsize="small")
            ax.set_xlabel(parameter, fontsize="small")
            ax.grid(alpha=0.3)
        for ax in axes.flat[len(metrics):]:
            ax.set_visible(False)
        fig.suptitle(f"{spec.scenario.stem}: metrics against {parameter} (mean, 95 % interval)")
        fig.tight_layout()
        path = spec.out / "plots" / f"{parameter}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        FigureCanvasAgg(fig).print_png(str(path))
        written.append(path)
    return written
