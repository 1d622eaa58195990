"""The pre-training set: the ``soft-explore`` run's ``data/explore.npz``, read safely.

Each sample there is a rest after a move: the actuation held ``a`` (N, 3), the move ``da``
that led to it, and the image motion ``dz`` (N, 2) measured over the move. The inverse map
learns ``[a − da, dz] → da``: from where the move started and what the image did, the move.
Samples whose motion was lost (NaN) are dropped, and with ``non_redundant`` also those
whose start had no chamber at zero (eq. 15).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from handeye_controllers.learning.storage import read_npz
from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError

__all__ = ["load_pretraining"]


def load_pretraining(path: str | Path, *, non_redundant: bool = True
                     ) -> tuple[FloatArray, FloatArray]:
    """Inputs x = [a_start, dz] (N, 5) and outputs y = da (N, 3) of an exploration set.

    Raises
    ------
    ConfigError
        The file is missing, not an ``.npz`` of numbers, or lacks the arrays.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"no pre-training set at {str(path)!r}; run "
                          "`handeye run scenarios/soft-manipulator-explore.toml --out "
                          "runs/explore` and give runs/explore/data/explore.npz",
                          path="pretrain")
    try:
        data = read_npz(path, f"pre-training set {str(path)!r}")
        a, da, dz = (data[k] for k in ("a", "da", "dz"))
    except (ConfigError, KeyError) as exc:
        raise ConfigError(f"{str(path)!r} is not an exploration set (arrays a, da, dz of "
                          f"numbers, as soft-explore writes): {exc}", path="pretrain") from exc
    if a.ndim != 2 or a.shape != da.shape or dz.shape != (len(a), 2):
        raise ConfigError(f"{str(path)!r}: expected a and da of shape (N, k) and dz of "
                          f"(N, 2), got {a.shape}, {da.shape}, {dz.shape}", path="pretrain")
    start = a - da
    keep = np.all(np.isfinite(np.c_[start, dz, da]), axis=1)
    if non_redundant:
        keep &= np.min(start, axis=1) <= 1e-6 * max(1.0, float(np.max(np.abs(start))))
    return np.c_[start, dz][keep], da[keep]
