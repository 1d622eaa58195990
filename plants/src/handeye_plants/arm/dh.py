"""An arm from its Denavit–Hartenberg table, in simmel's form (thesis appendix E).

Simmel (Simderella's simulator) read "any robot with rotational and/or translational
joints" as a DH matrix at start-up: per joint θ, α, e (the link length along x) and b (the
offset along z), frames assigned as in Fu et al. (1987). A file here is TOML:

.. code-block:: toml

    name = "OSCAR-6"
    columns = ["theta_deg", "alpha_deg", "e_cm", "b_cm"]   # simmel's DH matrix
    joints = ["revolute", "revolute", "revolute", "revolute", "revolute", "revolute"]
    table = [
        [0, -90,  0, 46],
        [0,   0, 51,  0],
        ...
    ]
    lower_deg = [...]     # optional joint ranges; the unit suffix of each key says its unit
    upper_deg = [...]

Each column and range key may end in a unit suffix of
:data:`handeye_hal.units.UNIT_SUFFIXES` (``_deg``, ``_cm``, ``_mm``; none: SI, rad and m);
a revolute joint's θ and a prismatic joint's b are offsets added to the joint variable.
Link i's transform is ``Rot_z(θ) · Trans_z(b) · Trans_x(e) · Rot_x(α)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from handeye_hal.arrays import FloatArray, as_vector
from handeye_hal.errors import ConfigError
from handeye_hal.scenario import parse_toml
from handeye_hal.units import split_unit
from handeye_plants.arm.chain import Chain, Step, motion

__all__ = ["DHTable", "TABLES", "load_dh", "parse_dh"]

TABLES = Path(__file__).parent / "tables"
"""The shipped DH tables (``oscar6.toml``)."""

COLUMNS = ("theta", "alpha", "e", "b")
UNITS = {"theta": "rad", "alpha": "rad", "e": "m", "b": "m"}


@dataclass(frozen=True)
class DHTable:
    """An arm's DH table in SI: per joint its kind and (θ, α, e, b), shape (n, 4)
    [rad, rad, m, m], and its joint ranges (n,) [rad or m] (±inf where none is given)."""

    name: str
    kinds: tuple[Literal["revolute", "prismatic"], ...]
    table: FloatArray
    lower: FloatArray
    upper: FloatArray

    @property
    def n_joints(self) -> int:
        return len(self.kinds)

    def chain(self) -> Chain:
        """The table as a :class:`~.chain.Chain`, links ``link1`` … ``linkN``."""
        z = np.array([0.0, 0.0, 1.0])
        steps = []
        for i, (kind, (theta, alpha, e, b)) in enumerate(
                zip(self.kinds, self.table, strict=True)):
            fixed = (motion("revolute", z, float(theta)) @ motion("prismatic", z, float(b))
                     @ motion("prismatic", np.array([1.0, 0.0, 0.0]), float(e))
                     @ motion("revolute", np.array([1.0, 0.0, 0.0]), float(alpha)))
            steps.append(Step(f"joint{i + 1}", kind, f"link{i + 1}", np.eye(4), z, fixed,
                              float(self.lower[i]), float(self.upper[i])))
        return Chain(self.name, "base", tuple(steps))

    def link_frames(self, q: FloatArray | Sequence[float]) -> list[FloatArray]:
        """Each link's frame in the base frame, (4, 4) [m], for joint values ``q`` (n,)."""
        return self.chain().link_frames(q)

    def forward(self, q: FloatArray | Sequence[float]) -> FloatArray:
        """The last link's frame (4, 4) [m] in the base frame."""
        return self.link_frames(q)[-1]


def _factor(key: str, unit: str, where: str) -> tuple[str, float]:
    """The name a unit-suffixed key stands for, and the factor to ``unit``."""
    name, factor, si = split_unit(key)
    if factor is None:
        return key, 1.0
    if si != unit:
        raise ConfigError(f"{where}: {key!r} is in {si}, but {name!r} is in {unit}")
    return name, factor


def parse_dh(raw: Mapping[str, Any], where: str = "DH table") -> DHTable:
    """A :class:`DHTable` from parsed TOML data (see the module's docstring)."""
    columns = raw.get("columns")
    if not isinstance(columns, list) or len(columns) != 4:
        raise ConfigError(f"{where}: 'columns' must name the four columns, e.g. "
                          '["theta_deg", "alpha_deg", "e_cm", "b_cm"]')
    order, factors = [], []
    for key in columns:
        base = split_unit(str(key))[0]
        if base not in COLUMNS:
            raise ConfigError(f"{where}: column {key!r}; expected theta, alpha, e and b, each "
                              "with an optional unit suffix")
        name, factor = _factor(str(key), UNITS[base], where)
        order.append(name)
        factors.append(factor)
    if sorted(order) != sorted(COLUMNS):
        raise ConfigError(f"{where}: columns {columns} must be theta, alpha, e and b once each")
    rows = raw.get("table")
    kinds = raw.get("joints")
    if not isinstance(rows, list) or not rows or not all(
            isinstance(r, list) and len(r) == 4 for r in rows):
        raise ConfigError(f"{where}: 'table' must be a list of rows of four numbers")
    if not isinstance(kinds, list) or len(kinds) != len(rows) or \
            any(k not in ("revolute", "prismatic") for k in kinds):
        raise ConfigError(f"{where}: 'joints' must give 'revolute' or 'prismatic' for each of "
                          f"the {len(rows)} rows")
    try:
        values = np.array(rows, dtype=float) * np.array(factors)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: 'table' holds something that is not a number") from exc
    if not np.all(np.isfinite(values)):
        raise ConfigError(f"{where}: 'table' holds a value that is not finite")
    table = values[:, [order.index(c) for c in COLUMNS]]
    ranges = {"lower": np.full(len(rows), -np.inf), "upper": np.full(len(rows), np.inf)}
    for key, value in raw.items():
        base = split_unit(key)[0]
        if base in ranges:
            unit = "rad" if all(k == "revolute" for k in kinds) else "m"
            factor = _factor(key, unit, where)[1]
            ranges[base] = as_vector(np.array(value, dtype=float) * factor, len(rows), key)
        elif key not in ("name", "columns", "joints", "table"):
            raise ConfigError(f"{where}: unknown key {key!r} (expected name, columns, joints, "
                              "table, lower, upper)")
    if np.any(ranges["lower"] >= ranges["upper"]):
        raise ConfigError(f"{where}: every joint's lower end must be below its upper end")
    return DHTable(str(raw.get("name", where)), tuple(kinds), table, ranges["lower"],
                   ranges["upper"])


def load_dh(path: str | Path) -> DHTable:
    """Read a DH table file (TOML, see the module's docstring)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read the DH table {str(path)!r}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start})") from exc
    return parse_dh(parse_toml(text, str(path)), str(path))
