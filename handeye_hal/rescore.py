"""Score a finished run again from its directory: ``handeye metrics RUN_DIR``.

A task's metrics are a pure function of the run's log and its parameters, so the
resolved ``config.toml`` and ``log.csv`` of a run are enough to compute them again, e.g.
after a metric was fixed or to score a run that was killed.
"""

from __future__ import annotations

from pathlib import Path

from handeye_hal.errors import ConfigError
from handeye_hal.plotting import plot_standard
from handeye_hal.products import score, write_metrics, write_products
from handeye_hal.recording import load_log
from handeye_hal.registry import Registry, default_registry
from handeye_hal.rig import construct
from handeye_hal.scenario import load_scenario

__all__ = ["rescore"]


def rescore(directory: str | Path, *, write: bool = True, plots: bool = False,
            registry: Registry | None = None) -> dict[str, float]:
    """The metrics of the run in ``directory``, computed again from its log.

    Parameters
    ----------
    write : bool
        Replace ``metrics.json`` with them, and the task's data files (``data/``)
        (:func:`~handeye_hal.products.write_products`, as the run did).
    plots : bool
        Draw ``plots/`` again as well (also without ``write``).

    Raises
    ------
    ConfigError
        The directory holds no run (``config.toml`` and the log), or the task it names is
        not installed.
    """
    directory = Path(directory)
    config = directory / "config.toml"
    if not config.is_file():
        raise ConfigError(f"{str(directory)!r} is not a run directory (no config.toml)")
    registry = registry or default_registry
    scenario = load_scenario(config, registry=registry)
    task = construct(scenario.task, "task", registry)
    log = load_log(directory)
    metrics = score(task, log) if log.rows else {}
    if write:
        write_metrics(directory, metrics)  # raises: the command must not pass on a stale file
        write_products(task, log, directory, scenario.name, metrics, plots=plots)
    elif plots and log.rows > 1:
        plot_standard(log, directory / "plots", scenario.name)
        task.plot(log, directory / "plots")
    return metrics
