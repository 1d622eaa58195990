"""Sizing a network for a sample set with AMEF: the grid, both fits, the answer, the plots.

:func:`size_network` runs the whole procedure of thesis 4.2.5 / 5.5.7 on samples (x, y):
networks over a grid of hidden units κ × learning-set sizes N with Monte-Carlo repeats,
scored on held-out samples; AMEF fitted in the form of eq. 2.18/4.4 and in the square-root
form of eq. 5.42, pmin/pmax chosen by leave-one-out; the minimal-resources line; and the
cheapest network of the wanted accuracy from the better-fitting form.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from handeye_controllers.learning.amef import (
    AmefModel,
    Form,
    SizingGrid,
    TrainAll,
    choose_orders,
    minimal_resources,
    size_grid,
)
from handeye_controllers.learning.storage import load_arrays, read_npz
from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.plotting import save_figure

__all__ = ["load_samples", "on_cluster", "plot_sizing", "size_network"]

FORMS: tuple[Form, ...] = ("power", "sqrt")


def load_samples(path: Path, learner: int = 0) -> tuple[FloatArray, FloatArray]:
    """Samples (x (n, n_in), y (n, n_out)) from a learned-state directory (learner
    ``learner``'s memory, ``l{learner}.x`` and ``.y``, e.g. ``RUN/learned`` of an
    eye-in-hand run; time-to-contact states saved before the learner bank have plain
    ``x`` and ``y``) or from an ``.npz`` with arrays ``x`` and ``y``."""
    path = Path(path)
    if path.is_dir():
        _, arrays = load_arrays(path)
        single = learner == 0 and "x" in arrays and "l0.x" not in arrays
        keys = ("x", "y") if single else (f"l{learner}.x", f"l{learner}.y")
        where = f"learned state {str(path)!r}"
    elif path.suffix == ".npz" and path.is_file():
        arrays = read_npz(path, f"samples {str(path)!r}")
        keys, where = ("x", "y"), f"{str(path)!r}"
    else:
        raise ConfigError(f"samples {str(path)!r}: expected a learned-state directory "
                          "(RUN/learned) or an .npz file with arrays x and y")
    missing = [k for k in keys if k not in arrays]
    if missing:
        raise ConfigError(f"{where} has no {missing} (it has {sorted(arrays)})")
    x, y = (np.asarray(arrays[k], dtype=float) for k in keys)
    if x.ndim == 0 or y.ndim == 0 or len(x) < 2 or x.size == 0 or y.size == 0:
        raise ConfigError(f"{where}: expected at least two samples, x (n, n_in) and y "
                          f"(n, n_out), got shapes {x.shape} and {y.shape}")
    x, y = x.reshape(len(x), -1), y.reshape(len(y), -1)
    if len(x) != len(y):
        raise ConfigError(f"{where}: {len(x)} inputs but {len(y)} outputs")
    finite = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(y), axis=1)
    if not finite.all():
        raise ConfigError(f"{where}: {int((~finite).sum())} samples are not finite")
    largest = float(max(np.abs(x).max(), np.abs(y).max()))
    if largest > 1e9:
        raise ConfigError(f"{where}: a value of {largest:.3g}; the networks train on scaled "
                          "samples (at most 1e9 in magnitude): scale x and y first")
    return x, y


def _fit_summary(model: AmefModel, scores: dict[tuple[int, int], float], accuracy: float,
                 grid: SizingGrid) -> dict[str, Any]:
    # the grid's κ up to twice its largest, its N up to ten times: AMEF extrapolates, but
    # not to networks far smaller or learning sets far smaller than it was fitted on
    ranges = {"hidden_range": (float(grid.hidden.min()), 2.0 * float(grid.hidden.max())),
              "samples_range": (float(grid.samples.min()), 10.0 * float(grid.samples.max()))}
    best = minimal_resources(model, accuracy, **ranges)
    low, high = float(grid.generalisation.min()), float(grid.generalisation.max())
    line = []
    for eps in np.geomspace(low, high, 12):
        point = minimal_resources(model, float(eps), **ranges)
        if point is not None:
            line.append([float(eps), point[0], point[1]])
    predicted = model(grid.hidden[:, None], grid.samples[None, :])
    return {
        "pmin": model.pmin, "pmax": model.pmax,
        "terms": [list(t) for t in model.terms],
        "coefficients": model.coefficients.tolist(),
        "leave_one_out_rms": scores[(model.pmin, model.pmax)],
        "scores": {f"{a}-{b}": v for (a, b), v in sorted(scores.items())},
        "fit_rms": float(np.sqrt(np.mean((predicted - grid.generalisation) ** 2))),
        "minimal": None if best is None else {"hidden": best[0], "samples": best[1]},
        "minimal_resources_line": line,
    }


def on_cluster(client: Any, progress: bool = True) -> TrainAll:
    """Trainings on the Dask cluster of ``client`` through the sweep engine's ``map_tasks``;
    the sample set, the same in every training, goes to each worker once."""
    from handeye_hal.sweep.engine import map_tasks

    def run_all(function: Callable[..., Any], items: Sequence[tuple[Any, ...]]) -> list[Any]:
        if not items:
            return []
        x, y = client.scatter([items[0][0], items[0][1]], broadcast=True)
        shared = [(x, y, *item[2:]) for item in items]
        return map_tasks(function, shared, client, progress=progress, desc="networks")

    return run_all


def size_network(x: FloatArray, y: FloatArray, *, accuracy: float, seed: int,
                 hidden: tuple[int, ...], samples: tuple[int, ...], repeats: int,
                 validation: int, evaluations: int = 300, error_scale: float = 1.0,
                 progress: Callable[[], object] | None = None,
                 run_all: TrainAll | None = None
                 ) -> tuple[dict[str, Any], SizingGrid, dict[str, AmefModel]]:
    """The sizing of a network for samples (x, y).

    Errors are RMS output errors times ``error_scale`` (e.g. 180/π to read radians in
    degrees); ``accuracy`` is the wanted ε0 in those units. Returns a JSON-ready summary,
    the grid of errors and the fitted model of each form. ``run_all`` runs the trainings
    elsewhere (:func:`on_cluster`); the grid is the same either way.
    """
    if not (math.isfinite(accuracy) and accuracy > 0):
        raise ConfigError(f"accuracy {accuracy}: expected a positive, finite error")
    if not (math.isfinite(error_scale) and error_scale > 0):
        raise ConfigError(f"error scale {error_scale}: expected a positive, finite factor")
    if len(set(hidden)) < 3 or len(set(samples)) < 3:
        raise ConfigError(f"a grid of {len(set(hidden))} hidden-unit and {len(set(samples))} "
                          "sample-size values cannot separate AMEF's κ and N terms; give at "
                          "least 3 of each (--hidden, --sizes)")
    try:
        grid = size_grid(x, y, np.random.default_rng(seed), hidden=hidden, samples=samples,
                         repeats=repeats, validation=validation, evaluations=evaluations,
                         progress=progress, run_all=run_all)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    grid = SizingGrid(grid.hidden, grid.samples, grid.learning * error_scale,
                      grid.generalisation * error_scale, grid.generalisation_sd * error_scale)
    k, n = np.meshgrid(grid.hidden, grid.samples, indexing="ij")
    models: dict[str, AmefModel] = {}
    fits: dict[str, dict[str, Any]] = {}
    for form in FORMS:
        model, scores = choose_orders(k, n, grid.generalisation, form=form)
        models[form] = model
        fits[form] = _fit_summary(model, scores, accuracy, grid)
    chosen = min(FORMS, key=lambda f: fits[f]["leave_one_out_rms"])
    # ε0 met by the grid's smallest network already: the answer is below the grid
    easy = bool(models[chosen](grid.hidden.min(), grid.samples.min()) <= accuracy)
    minimal = fits[chosen]["minimal"]
    answer = None if minimal is None else {
        "form": chosen, "hidden": math.ceil(minimal["hidden"]),
        "samples": math.ceil(minimal["samples"])}
    summary: dict[str, Any] = {
        "accuracy": accuracy, "error_scale": error_scale, "seed": seed,
        "n_samples": len(x), "inputs": int(x.shape[1]), "outputs": int(y.shape[1]),
        "repeats": repeats, "validation": validation, "evaluations": evaluations,
        "grid": {"hidden": grid.hidden.tolist(), "samples": grid.samples.tolist(),
                 "learning": grid.learning.tolist(),
                 "generalisation": grid.generalisation.tolist(),
                 "generalisation_sd": grid.generalisation_sd.tolist()},
        "fits": fits, "answer": answer, "met_by_smallest": easy}
    return summary, grid, models


def plot_sizing(summary: dict[str, Any], grid: SizingGrid, models: dict[str, AmefModel],
                directory: Path) -> list[Path]:
    """``errors.png`` (figures 4.6/5.14: errors against N per κ with the model) and
    ``minimal-resources.png`` (figures 2.3/5.15: contours of ε(κ, N), the minimal-resources
    line and the answer)."""
    chosen = summary["answer"]["form"] if summary["answer"] else "power"
    model = models[chosen]
    fit = summary["fits"][chosen]
    label = f"AMEF({model.pmin}, {model.pmax}), {chosen} form"
    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot()
    dense = np.linspace(grid.samples.min(), grid.samples.max(), 200)
    for a, k in enumerate(grid.hidden):
        line = ax.errorbar(grid.samples, grid.generalisation[a], grid.generalisation_sd[a],
                           fmt="o", capsize=2, label=f"κ = {k:g} (test)")
        colour = line[0].get_color()
        ax.plot(grid.samples, grid.learning[a], "x--", color=colour, alpha=0.6)
        ax.plot(dense, model(k, dense), "-", color=colour)
    ax.axhline(summary["accuracy"], color="k", lw=0.8, ls=":", label="ε0")
    ax.set_xlabel("learning samples N")
    ax.set_ylabel("RMS output error")
    ax.set_title(f"{label}: test (dots), learning (x), model (lines)")
    ax.legend(fontsize="small")
    paths = [save_figure(fig, Path(directory) / "errors.png")]

    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot()
    kk, nn = np.meshgrid(np.linspace(grid.hidden.min(), grid.hidden.max(), 120),
                         np.linspace(grid.samples.min(), grid.samples.max(), 120))
    contours = ax.contour(nn, kk, model(kk, nn), levels=14, linewidths=0.8)
    ax.clabel(contours, fontsize="x-small")
    points = np.array(fit["minimal_resources_line"]).reshape(-1, 3)
    inside = (points[:, 1] <= grid.hidden.max()) & (points[:, 2] <= grid.samples.max())
    ax.plot(points[inside, 2], points[inside, 1], "k.", label="minimal resources")
    if summary["answer"]:
        m = fit["minimal"]
        ax.plot(m["samples"], m["hidden"], "r*", ms=12,
                label=f"ε0 = {summary['accuracy']:g}: κ = {m['hidden']:.1f}, "
                      f"N = {m['samples']:.0f}")
    ax.set_xlabel("learning samples N")
    ax.set_ylabel("hidden units κ")
    ax.set_title(f"{label}: contours of ε(κ, N)")
    ax.legend(fontsize="small")
    paths.append(save_figure(fig, Path(directory) / "minimal-resources.png"))
    return paths
