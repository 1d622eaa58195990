"""Run a sweep's points on Dask: an embedded local cluster, or any existing one.

Every point runs :func:`run_point` on a worker, which runs it in a single-threaded
process of its own (:mod:`handeye_hal.sweep.run_process`), and becomes an ordinary run
directory under ``<out>/runs/``. A point that already has a completed run with the same
configuration hash is skipped, so a sweep can be resumed, and run again without doing any
work. A point that fails is recorded with its error and the sweep goes on; a point whose
worker died is retried once (Dask ``retries=1``) after its partial directory is moved
aside into ``<out>/attempts/`` (nothing is deleted).

The embedded cluster (:func:`sweep_client` without an address) has one worker process
per core, each with one thread, bound to 127.0.0.1 (its HTTP server and dashboard too).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import shutil
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from handeye_hal.errors import ConfigError, HandeyeError, MissingDependencyError
from handeye_hal.stopping import Terminated
from handeye_hal.sweep.spec import Point, SweepSpec

__all__ = ["SweepStopped", "execute_point", "map_tasks", "point_status", "run_point",
           "run_sweep", "sweep_client"]

log = logging.getLogger(__name__)


def _distributed() -> Any:
    try:
        import distributed
    except ModuleNotFoundError as exc:
        raise MissingDependencyError("sweeps run on Dask; install it with: pip install "
                                     "'handeye-hal[sweep]'") from exc
    return distributed


@contextlib.contextmanager
def sweep_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A Dask client: of the cluster at ``scheduler`` (``tcp://host:port``), or of an
    embedded local cluster of ``workers`` processes (default: one per core)."""
    distributed = _distributed()
    if workers is not None and workers < 1:
        raise ConfigError(f"expected at least one worker, got {workers}", path="--workers")
    if scheduler is not None:
        if not re.fullmatch(r"(tcp|tls|inproc|ucx|ws|wss)://[^\s/]+", scheduler):
            raise ConfigError(f"expected the scheduler's address as tcp://HOST:PORT, got "
                              f"{scheduler!r}", path="--scheduler")
        try:
            client = distributed.Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}; "
                              "start one with `dask scheduler` (docs/sweeps.md)") from exc
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    # the scheduler's HTTP server (the dashboard, when bokeh is installed) on a free port
    # of the loopback interface only, as the scheduler and the workers
    with distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                  silence_logs=logging.ERROR) as cluster, \
            distributed.Client(cluster) as client:
        yield client


def map_tasks(function: Callable[..., Any], items: Sequence[Any], client: Any, *,
              progress: bool = True, desc: str = "tasks") -> list[Any]:
    """``[function(*item) for item in items]`` on the cluster of ``client``, in order.

    For studies that are not scenario runs (the optimisers' table, network sizing); a task
    whose worker dies is retried once.
    """
    from tqdm import tqdm

    distributed = _distributed()
    futures = {client.submit(function, *item, pure=False, retries=1): i
               for i, item in enumerate(items)}
    out: list[Any] = [None] * len(items)
    with tqdm(total=len(items), desc=desc, disable=not progress, leave=False) as bar:
        for future in distributed.as_completed(futures):
            out[futures[future]] = future.result()
            bar.update(1)
    return out


def point_status(directory: Path, config_hash: str) -> str | None:
    """``"completed"``, another status, or None when ``directory`` holds no run of it."""
    try:
        manifest = json.loads((directory / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    if manifest.get("config_hash") not in (None, config_hash):
        return None
    return str(manifest.get("status"))


def _set_aside(directory: Path) -> None:
    """Move an unfinished attempt out of the way, keeping everything it wrote."""
    if not directory.exists():
        return
    attempts = directory.parent.parent / "attempts"
    attempts.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        target = attempts / f"{directory.name}.{k}"
        if not target.exists():
            shutil.move(str(directory), str(target))
            return


_runners = threading.local()


def run_point(scenario: str, overrides: Sequence[str], seed: int, directory: str,
              config_hash: str, sweep: str = "") -> dict[str, Any]:
    """Run one point (a Dask task); return its row: status, metrics, wall time, error.

    The point runs in this worker thread's run process (:mod:`handeye_hal.sweep.run_process`),
    away from the worker's own threads.
    """
    from handeye_hal.sweep.run_process import PointRunner

    if not hasattr(_runners, "runner"):
        _runners.runner = PointRunner()
    row: dict[str, Any] = _runners.runner.run({
        "scenario": scenario, "overrides": list(overrides), "seed": seed,
        "directory": directory, "config_hash": config_hash, "sweep": sweep})
    return row


def execute_point(scenario: str, overrides: Sequence[str], seed: int, directory: str,
                  config_hash: str) -> dict[str, Any]:
    """Run one point in this process; return its row: status, metrics, wall time, error."""
    from handeye_hal.runner import run_scenario
    from handeye_hal.scenario import load_scenario

    path = Path(directory)
    start = time.perf_counter()
    row: dict[str, Any] = {"status": "failed", "error": "", "metrics": {}}
    if point_status(path, config_hash) == "completed":
        row.update(status="completed", skipped=True)
        row["metrics"] = json.loads((path / "metrics.json").read_text())
        return row
    _set_aside(path)
    try:
        result = run_scenario(load_scenario(scenario, list(overrides), seed=seed), path,
                              progress=False, manifest_extra={"config_hash": config_hash})
        row.update(status=result.status, metrics=result.metrics)
    except HandeyeError as exc:
        row["error"] = f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # a bug in a plug-in must not stop the sweep
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["wall_time"] = time.perf_counter() - start
    return row


def run_sweep(spec: SweepSpec, connect: Callable[[], contextlib.AbstractContextManager[Any]],
              *, progress: bool = True,
              on_result: Callable[[Point, dict[str, Any]], None] | None = None
              ) -> list[tuple[Point, dict[str, Any]]]:
    """Run every point of ``spec`` not yet completed; return (point, row) for all of them,
    in the order of the points.

    ``connect()`` gives the Dask client as a context manager (e.g. ``sweep_client``); it is
    not called when every point is already completed.
    """
    points = spec.points()
    runs = spec.out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    rows: dict[int, dict[str, Any]] = {}
    pending = []
    for i, point in enumerate(points):
        directory = runs / point.name
        if point_status(directory, point.config_hash) == "completed":
            rows[i] = {"status": "completed", "skipped": True, "error": "",
                       "metrics": json.loads((directory / "metrics.json").read_text()),
                       "wall_time": _wall_time(directory)}
        else:
            pending.append(i)
    if pending:
        started = time.time()
        try:
            with connect() as client:
                _run_pending(spec, points, pending, rows, client, progress, on_result)
        except (KeyboardInterrupt, Terminated) as exc:
            for i in pending:  # what each point that did not report got to
                rows.setdefault(i, _unreported(runs / points[i].name, started))
            raise SweepStopped([(point, rows[i]) for i, point in enumerate(points)],
                               signal.SIGINT if isinstance(exc, KeyboardInterrupt)
                               else exc.signum) from exc
    return [(point, rows[i]) for i, point in enumerate(points)]


class SweepStopped(Exception):
    """A signal stopped the sweep; ``results`` holds every point's row as far as it got
    (points stopped mid-run say ``interrupted`` or ``terminated``, points never started
    ``not run``) and ``signum`` the signal."""

    def __init__(self, results: list[tuple[Point, dict[str, Any]]], signum: int) -> None:
        super().__init__(f"the sweep was stopped by {signal.Signals(signum).name}")
        self.results, self.signum = results, signum


def _unreported(directory: Path, since: float) -> dict[str, Any]:
    """The row of a point that did not report: from its manifest, if it started in this
    invocation (after ``since``, a wall-clock time [s]; an earlier attempt's is no news)."""
    try:
        if (directory / "manifest.json").stat().st_mtime < since:
            return {"status": "not run", "error": "", "metrics": {}}
        manifest = json.loads((directory / "manifest.json").read_text())
        status = str(manifest.get("status", "not run"))
    except (OSError, ValueError, AttributeError):
        return {"status": "not run", "error": "", "metrics": {}}
    metrics = manifest.get("metrics") if isinstance(manifest.get("metrics"), dict) else {}
    return {"status": status, "error": str(manifest.get("error") or ""),
            "metrics": metrics or {}, "wall_time": _wall_time(directory)}


def _run_pending(spec: SweepSpec, points: list[Point], pending: list[int],
                 rows: dict[int, dict[str, Any]], client: Any, progress: bool,
                 on_result: Callable[[Point, dict[str, Any]], None] | None) -> None:
    from tqdm import tqdm

    distributed = _distributed()
    sweep_id = uuid.uuid4().hex  # Ctrl-C stops this invocation's points, not a later one's
    futures = {}
    for i in pending:
        point = points[i]
        directory = (spec.out / "runs" / point.name).resolve()
        future = client.submit(run_point, str(spec.scenario), list(point.overrides),
                               point.seed, str(directory), point.config_hash, sweep_id,
                               key=f"handeye-{point.name}", pure=False, retries=1)
        futures[future] = i
    bar = tqdm(total=len(points), initial=len(points) - len(pending), desc=spec.out.name,
               unit="run", disable=not progress, leave=False, dynamic_ncols=True)
    try:
        for future in distributed.as_completed(futures):
            i = futures[future]
            try:
                rows[i] = future.result()
            except Exception as exc:  # the worker died twice, or the cluster went away
                rows[i] = {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                           "metrics": {}}
            if on_result is not None:
                on_result(points[i], rows[i])
            bar.update(1)
    except (KeyboardInterrupt, Terminated):  # no new point starts, running ones stop, say so
        from handeye_hal.sweep.run_process import stop_points

        with contextlib.suppress(Exception):  # a worker that is gone has nothing running
            client.run(stop_points, sweep_id)
            # a point caught still starting up misses the signal; it ends with its worker
            distributed.wait(list(futures), timeout=30)
        raise
    finally:
        bar.close()


def _wall_time(directory: Path) -> float:
    try:
        return float(json.loads((directory / "manifest.json").read_text())["wall_time"])
    except (OSError, ValueError, KeyError):
        return float("nan")
