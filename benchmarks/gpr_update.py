"""Local GPs against one batch GP on the soft manipulator's inverse map (seed 003).

On an exploration set (``runs/explore/data/explore.npz`` if there is one, else a fresh
short exploration), both learn Δa = Φ(a − Δa, Δz) from the same training samples:

* accuracy: RMS error of the predicted move on held-out samples [kPa], for the local
  models (6 clusters, 300 samples each at most, the paper's) and for scikit-learn's
  ``GaussianProcessRegressor`` on all samples with the same kernel and hyperparameters;
* cost of learning one more sample: the local models' incremental update (Cholesky
  append, and drop-oldest once full) against refitting the batch GP (a fresh
  factorisation of all samples), as a ratio;
* cost of one prediction (the blend of every local model against the batch GP).

    python benchmarks/gpr_update.py          # full measurement
    python benchmarks/gpr_update.py --short  # correctness run (CI)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from handeye_controllers.gpr.fit import pretrain
from handeye_controllers.gpr.local import LocalGPR
from handeye_controllers.gpr.pretraining import load_pretraining
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]


def exploration_set(samples: int, work: Path) -> Path:
    existing = REPO / "runs" / "explore" / "data" / "explore.npz"
    if existing.is_file() and samples >= 1000:
        return existing
    scenario = load_scenario(REPO / "scenarios" / "soft-manipulator-explore.toml",
                             [f"task.samples={samples}", "recording.plots=false"])
    run_scenario(scenario, work / "explore", progress=False)
    return work / "explore" / "data" / "explore.npz"


def batch_gp(model: LocalGPR, x: np.ndarray, y: np.ndarray, s: int
             ) -> GaussianProcessRegressor:
    """scikit-learn's GP with the local models' kernel of output ``s``, fitted on all."""
    h = model.hyper[s]
    kernel = ConstantKernel(h.signal, "fixed") * RBF(h.lengths, "fixed") + \
        WhiteKernel(h.noise, "fixed")
    return GaussianProcessRegressor(kernel, optimizer=None).fit(
        x / model.input_scale, y[:, s] / model.output_scale[s])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    train, online, test = (120, 30, 40) if args.short else (1000, 300, 500)
    with TemporaryDirectory() as work:
        x, y = load_pretraining(exploration_set(300 if args.short else 3000, Path(work)))
    if len(x) < train + online + test:
        raise SystemExit(f"the exploration set has {len(x)} usable samples, fewer than "
                         f"{train + online + test}")
    order = np.random.default_rng(0).permutation(len(x))
    tr, on, te = np.split(order[:train + online + test], [train, train + online])
    model = pretrain(x[tr], y[tr], np.random.default_rng(1), n_actuators=3, clusters=6,
                     capacity=300, threshold=0.1, fit_points=300 if args.short else 500)
    start = time.perf_counter()
    for i in on:
        model.update(x[i], y[i])
    local_update = (time.perf_counter() - start) / len(on)
    seen = np.r_[tr, on]
    start = time.perf_counter()
    batches = [batch_gp(model, x[seen], y[seen], s) for s in range(3)]
    batch_update = time.perf_counter() - start  # what one more sample costs it: a refit
    start = time.perf_counter()
    local = np.array([model.predict(x[i]) for i in te])
    local_predict = (time.perf_counter() - start) / len(te)
    start = time.perf_counter()
    batch = np.column_stack([b.predict(x[te] / model.input_scale) * model.output_scale[s]
                             for s, b in enumerate(batches)])
    batch_predict = (time.perf_counter() - start) / len(te)

    def rms(predicted: np.ndarray) -> float:
        return float(np.sqrt(np.mean((predicted - y[te]) ** 2)) / 1e3)

    figures = {"samples_seen": float(len(seen)), "local_models": float(len(model.models)),
               "local_rms_kpa": rms(local), "batch_rms_kpa": rms(batch),
               "local_update_ms": 1e3 * local_update, "batch_refit_ms": 1e3 * batch_update,
               "refit_over_update": batch_update / local_update,
               "local_predict_ms": 1e3 * local_predict,
               "batch_predict_ms": 1e3 * batch_predict}
    if not all(np.isfinite(v) for v in figures.values()):
        raise SystemExit(f"no measurement: {figures}")
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print("local GPs against a batch GP, the inverse map of the soft manipulator"
          + (" (short run: not a measurement)" if args.short else ""))
    print(f"  {len(seen)} samples seen, {len(model.models)} local models")
    print(f"  held-out RMS error of Δa: local {figures['local_rms_kpa']:.2f} kPa, batch "
          f"{figures['batch_rms_kpa']:.2f} kPa")
    print(f"  one more sample: local update {figures['local_update_ms']:.2f} ms, batch refit "
          f"{figures['batch_refit_ms']:.1f} ms ({figures['refit_over_update']:.0f}×)")
    print(f"  one prediction: local {figures['local_predict_ms']:.3f} ms, batch "
          f"{figures['batch_predict_ms']:.3f} ms")


if __name__ == "__main__":
    main()
