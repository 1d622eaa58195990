"""``handeye size-network ...``: the sub-command this distribution adds to the CLI."""

from __future__ import annotations

import argparse
import functools
import json
import math
from pathlib import Path
from typing import Any

from handeye_hal.errors import ConfigError

__all__ = ["register_size_network"]


def _counts(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated whole numbers, "
                                         "e.g. 10,20,30,40") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: every value must be at least 1")
    return tuple(sorted(set(values)))


def register_size_network(subparsers: Any) -> None:
    """Add ``handeye size-network SAMPLES --accuracy EPS [...]``."""
    size = subparsers.add_parser(
        "size-network", help="size a feed-forward network for a sample set with AMEF",
        description="Train networks over a grid of hidden units x learning-set sizes "
                    "(Monte-Carlo repeats, held-out test samples), fit AMEF in the power "
                    "and the square-root form, and give the cheapest network (least "
                    "hidden units x samples) of the wanted accuracy; see docs/controllers.md.")
    size.add_argument("samples", type=Path,
                      help="a learned-state directory (RUN/learned) or an .npz with x and y")
    size.add_argument("--accuracy", type=float, required=True,
                      help="wanted RMS output error ε0, in the units of the output "
                           "(after --degrees / --error-scale)")
    size.add_argument("--hidden", type=_counts, default=(10, 20, 30, 40),
                      help="hidden units of the grid (default 10,20,30,40)")
    size.add_argument("--sizes", type=_counts, default=(50, 100, 200, 400, 800),
                      help="learning-set sizes of the grid (default 50,100,200,400,800)")
    size.add_argument("--repeats", type=int, default=5,
                      help="Monte-Carlo repeats per grid point (default 5)")
    size.add_argument("--validation", type=int, default=500,
                      help="held-out samples each network is scored on (default 500)")
    size.add_argument("--evaluations", type=int, default=300,
                      help="error evaluations of the CG training (default 300)")
    scale = size.add_mutually_exclusive_group()
    scale.add_argument("--degrees", action="store_true",
                       help="outputs are in radians; report errors in degrees")
    scale.add_argument("--error-scale", type=float, default=1.0,
                       help="multiply output errors by this factor (default 1)")
    size.add_argument("--learner", type=int, default=0,
                      help="which learner's samples of a learned state (default 0)")
    size.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    size.add_argument("--dask", action="store_true",
                      help="train the grid's networks on a Dask cluster (extra "
                           "handeye-hal[sweep]): an embedded one, or --scheduler's")
    size.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                      help="with --dask: an existing Dask scheduler")
    size.add_argument("--workers", type=int,
                      help="with --dask: worker processes of the embedded cluster "
                           "(default: one per core)")
    size.add_argument("--out", type=Path, default=Path("sizing"),
                      help="directory for sizing.json and the plots (default ./sizing)")
    size.set_defaults(func=_size_network)


def _size_network(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from handeye_controllers.learning.sizing import (
        load_samples,
        on_cluster,
        plot_sizing,
        size_network,
    )

    if args.repeats < 1 or args.validation < 1 or args.evaluations < 1:
        raise ConfigError("--repeats, --validation and --evaluations must be at least 1")
    x, y = load_samples(args.samples, learner=args.learner)
    scale = 180.0 / math.pi if args.degrees else args.error_scale
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {str(out)!r}: cannot create it ({exc.strerror or exc})") \
            from exc
    if (args.scheduler or args.workers) and not args.dask:
        raise ConfigError("--scheduler and --workers go with --dask")
    sizing = functools.partial(
        size_network, x, y, accuracy=args.accuracy, seed=args.seed, hidden=args.hidden,
        samples=args.sizes, repeats=args.repeats, validation=args.validation,
        evaluations=args.evaluations, error_scale=scale)
    if args.dask:
        from handeye_hal.sweep.engine import sweep_client

        with sweep_client(args.scheduler, args.workers) as client:
            summary, grid, models = sizing(run_all=on_cluster(client))
    else:
        total = len(args.hidden) * len(args.sizes) * args.repeats
        with tqdm(total=total, desc="networks", unit="net", leave=False) as bar:
            summary, grid, models = sizing(progress=bar.update)
    summary["samples_from"] = str(Path(args.samples).resolve())
    (out / "sizing.json").write_text(json.dumps(summary, indent=2) + "\n")
    plots = plot_sizing(summary, grid, models, out)
    for form, fit in summary["fits"].items():
        minimal = fit["minimal"]
        where = "not reached in the range" if minimal is None else \
            f"κ = {minimal['hidden']:.1f}, N = {minimal['samples']:.0f}"
        print(f"{form:5s} AMEF({fit['pmin']}, {fit['pmax']}): leave-one-out RMS "
              f"{fit['leave_one_out_rms']:.3g}; ε0 = {args.accuracy:g} at {where}")
    answer = summary["answer"]
    if answer is None and summary["met_by_smallest"]:
        print(f"ε0 = {args.accuracy:g} is met by the grid's smallest network already: try "
              "fewer hidden units and samples (--hidden, --sizes) or a smaller --accuracy")
    elif answer is None:
        print(f"no network of the grid's range reaches ε0 = {args.accuracy:g}: try more "
              "hidden units or samples (--hidden, --sizes) or a larger --accuracy")
    else:
        print(f"answer ({answer['form']} form): {answer['hidden']} hidden units, "
              f"{answer['samples']} learning samples")
    print(f"wrote {out / 'sizing.json'} and {', '.join(p.name for p in plots)}")
    return 0
