"""``broyden``: uncalibrated image-based visual servo with a Broyden-updated Jacobian.

The model-free method most users would try first on a robot without a model (Jägersand,
Hosoda & Asada; Hutchinson et al.): the image motion of a small move is linear,
``Δz ≈ J·Δa`` with J (2, n) the image Jacobian of the actuation. Each frame the move is
the least-norm solution ``Δa = J⁺·Δz*`` of the wanted motion (the same Δz*, step limits and
eq. 15 as ``local-gpr``), and after it J is corrected by Broyden's rank-one update
``J ← J + α·(Δz − J·Δa)·Δaᵀ / (Δaᵀ·Δa)``. The first J is the least-squares fit of an
exploration set's moves, or, without one, is measured by a probing move of each chamber.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from handeye_controllers.gpr.pretraining import load_pretraining
from handeye_controllers.image_servo import (
    GOAL_FIELDS,
    TARGET_FEATURES,
    ImageGoal,
    finite,
    non_redundant,
    wanted_motion,
)
from handeye_hal.arrays import FloatArray
from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError
from handeye_hal.signals import Signal
from handeye_hal.types import Command, Observation, Reference, RigDescription
from handeye_hal.units import Pascals

__all__ = ["BroydenController"]


class BroydenController(Controller):
    """Image-based visual servo with a Broyden-estimated Jacobian.

    Parameters
    ----------
    pretrain : str
        An exploration set for the first Jacobian (least squares); empty: probe.
    probe : float
        Size of each chamber's probing move without a set [Pa].
    rate : float
        Broyden's α (0: a fixed Jacobian).
    gain, max_motion, max_step, project, perceiver :
        As for ``local-gpr``.
    """

    requires = frozenset({"valves", "camera"})
    needs_reference = GOAL_FIELDS
    conformance = MappingProxyType({
        "joints": 2, "reference": {"target_index": 0.0, "desired_position": (0.0, 0.0)},
        "perception": {"scene": {"name": "template", "block": 24, "target_block": 16,
                                 "target_search": 8, "targets": [[20.0, 12.0]],
                                 "min_score": 0.5}}})

    def __init__(self, rig: RigDescription, *, pretrain: str = "", probe: Pascals = 20e3,
                 rate: float = 0.5, gain: float = 0.5, max_motion: float = 12.0,
                 max_step: Pascals = 20e3, project: bool = True,
                 perceiver: str = "scene") -> None:
        super().__init__(rig)
        rig.require_features("broyden", perceiver, TARGET_FEATURES, example="template")
        for key, value in (("probe", probe), ("gain", gain), ("max_motion", max_motion),
                           ("max_step", max_step)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        if not 0 <= rate <= 1:
            raise ConfigError(f"must be in [0, 1], got {rate}", path="rate")
        n = rig.n_channels
        self.initial: FloatArray | None = None
        if pretrain:
            x, moves = load_pretraining(pretrain, non_redundant=project)
            if moves.shape[1] != n:
                raise ConfigError(f"the set drives {moves.shape[1]} chambers, the rig has "
                                  f"{n}", path="pretrain")
            solution = np.linalg.lstsq(moves, x[:, n:], rcond=None)[0]  # Δz ≈ Δa·Jᵀ
            self.initial = np.asarray(solution.T, dtype=float)
        self.probe, self.rate = probe, rate
        self.gain, self.max_motion, self.max_step = gain, max_motion, max_step
        self.project, self.perceiver = project, perceiver
        self.high = rig.pressure_range[1]

    def reset(self, rng: np.random.Generator) -> None:
        n = self.rig.n_channels
        self.jacobian = None if self.initial is None else self.initial.copy()
        self._columns: dict[int, list[FloatArray]] = {k: [] for k in range(n)}
        self._a: FloatArray | None = None
        self._pending: FloatArray | None = None
        self._sequence = -1
        self._out: dict[str, Any] = {"error": np.full(2, np.nan),
                                     "wanted": np.full(2, np.nan)}

    def step(self, observation: Observation, reference: Reference) -> Command:
        frame = observation.frame
        if frame is None or frame.sequence == self._sequence:
            return Command()
        self._sequence = frame.sequence
        features = observation.features[self.perceiver]
        n = self.rig.n_channels
        if self._a is None:
            measured = observation.pressures.p if observation.pressures else np.zeros(n)
            self._a = non_redundant(measured, self.high, False) + self.probe
        self._update(features["motion"])
        goal = ImageGoal.of(reference, features)
        self._out = {"error": goal.error, "wanted": np.full(2, np.nan)}
        if self.jacobian is None:  # probing: each chamber up, then back, until measured
            move = self._next_probe()
        elif not finite(goal.position):
            return Command()
        else:
            wanted = wanted_motion(goal.error, self.gain, self.max_motion)
            move = np.clip(np.linalg.pinv(self.jacobian) @ wanted, -self.max_step,
                           self.max_step)
            self._out["wanted"] = wanted
        probing = self.jacobian is None
        target = non_redundant(self._a + move, self.high, self.project and not probing)
        self._pending = target - self._a
        self._a = target
        return Command(pressures=target)

    def _next_probe(self) -> FloatArray:
        """+probe on the first chamber still short of two measurements, or back down."""
        n = self.rig.n_channels
        k = min(k for k, c in self._columns.items() if len(c) < 2)
        up = self._a is not None and self._a[k] <= self.probe * 1.5
        return (1.0 if up else -1.0) * self.probe * np.eye(n)[k]

    def _update(self, motion: FloatArray) -> None:
        move, self._pending = self._pending, None
        if move is None or not finite(motion) or not np.any(move):
            return
        if self.jacobian is None:  # a probe: an estimate of its chamber's column of J
            k = int(np.argmax(np.abs(move)))
            self._columns[k].append(motion / float(move[k]))
            if all(len(c) >= 2 for c in self._columns.values()):
                self.jacobian = np.column_stack([np.mean(self._columns[k], axis=0)
                                                 for k in sorted(self._columns)])
            return
        error = motion - self.jacobian @ move
        self.jacobian = self.jacobian + self.rate * np.outer(error, move) / float(move @ move)

    def signals(self) -> tuple[Signal, ...]:
        xy = ("x", "y")
        return (Signal("error", "px", "wanted − current position of the goal's target",
                       (2,), xy),
                Signal("wanted", "px", "image motion asked for (NaN: probing)", (2,), xy))

    def diagnostics(self) -> Mapping[str, Any]:
        return MappingProxyType(self._out)
