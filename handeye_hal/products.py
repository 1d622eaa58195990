"""A run's products, written once: its metrics, the task's data files and the plots.

Both ``handeye run`` (:mod:`handeye_hal.runner`, at the end of every run, also a failed
one) and ``handeye metrics RUN_DIR`` (:mod:`handeye_hal.rescore`, from the log alone) use
:func:`score` and :func:`write_products`, so a run scored again from its directory gives
what the run gave.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping
from pathlib import Path

from handeye_hal.files import write_text_atomic
from handeye_hal.plotting import plot_standard
from handeye_hal.runlog import RunLog
from handeye_hal.shadows import shadow_metrics, shadow_plot
from handeye_hal.signals import qualified
from handeye_hal.task import STANDARD_SIGNALS, Task

__all__ = ["score", "task_view", "write_metrics", "write_products"]

log = logging.getLogger(__name__)


def task_view(task: Task, run_log: RunLog) -> RunLog:
    """``run_log`` as the task may read it: the standard signals, its own, the other
    plug-ins' signals it declares in ``reads`` and the signal family it ``judges``."""
    own = {s.name for s in qualified("task", task.signals())}
    family = task.judges.log_names() if task.judges is not None else frozenset()
    return run_log.visible_to(f"task {type(task).__name__}",
                              STANDARD_SIGNALS | task.reads | family | own)


def score(task: Task, run_log: RunLog) -> dict[str, float]:
    """The task's metrics of a log, reading only the signals the task may read, and the
    shadows' divergence (:func:`~handeye_hal.shadows.shadow_metrics`) where it has some."""
    metrics = {k: float(v) for k, v in task.metrics(task_view(task, run_log)).items()}
    return {**metrics, **shadow_metrics(run_log)}


def write_metrics(directory: Path, metrics: Mapping[str, float]) -> None:
    """``metrics.json``: non-finite values as ``null`` (JSON has no NaN), replaced in one
    step (a full disk leaves the old file or none, never an empty one)."""
    clean = {k: (float(v) if math.isfinite(float(v)) else None) for k, v in metrics.items()}
    write_text_atomic(Path(directory) / "metrics.json", json.dumps(clean, indent=2) + "\n")


def write_products(task: Task, run_log: RunLog, directory: Path, title: str,
                   metrics: Mapping[str, float], *, plots: bool = True,
                   quiet: bool = False) -> None:
    """Write ``metrics.json``, the task's data files (``data/``, :meth:`Task.write_data`) and,
    with ``plots``, the standard and the task's plots (``plots/``) into ``directory``.

    Never raises: a part that cannot be written is logged (as already reported with
    ``quiet``, for a failed run whose console line says why) and the others are still
    written.
    """
    extra = {"reported": True} if quiet else {}
    directory = Path(directory)
    try:
        write_metrics(directory, metrics)
    except OSError as exc:
        log.error("metrics.json could not be written: %s", exc, extra=extra)
    if run_log.rows:
        try:
            task.write_data(task_view(task, run_log), directory / "data")
        except Exception as exc:
            log.warning("the task's data files could not be written: %s", exc, extra=extra)
    if plots and run_log.rows > 1:
        try:
            plot_standard(run_log, directory / "plots", title)
            shadow_plot(run_log, directory / "plots", title)
            task.plot(run_log, directory / "plots")
        except Exception as exc:
            log.warning("plotting failed: %s", exc, extra=extra)
