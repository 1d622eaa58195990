"""``soft-statics``: the soft manipulator's step response and its sag under each payload.

After ``settle`` seconds at rest, the chambers step to ``step_pressures`` for ``hold``
seconds (the step's settling time and overshoot), go back to zero, and then the payload
takes each value of ``payloads`` in turn for ``hold`` seconds (reached at the plant's
``payload_rate``, as the paper's water), the tip's deflection from its unloaded rest
measured at the end of each. The metrics are functions of the log: ``step_settling_s``
(until the tip stays within 2 % of its travel), ``step_overshoot_pct`` and
``deflection_<g>g_mm`` per payload.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Annotated

import numpy as np
from numpy.typing import ArrayLike

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.plant import Plant
from handeye_hal.plotting import time_plot
from handeye_hal.references import pressure_field
from handeye_hal.runlog import RunLog
from handeye_hal.signals import Signal
from handeye_hal.task import Task
from handeye_hal.types import Observation, Reference, RigDescription
from handeye_hal.units import Seconds, Unit

__all__ = ["StaticsTask"]


class StaticsTask(Task):
    """Step response and payload sag of the soft manipulator.

    Parameters
    ----------
    step_pressures : tuple of 3 float
        Chamber pressures of the step [Pa].
    payloads : tuple of float
        Payloads hung at the tip in turn [kg].
    settle, hold : float
        Rest before the step, and how long each step and payload is held [s].
    """

    requires = frozenset({"valves"})
    plant = "soft-manipulator"
    conformance = MappingProxyType({"parameters": {"settle": 0.2, "hold": 0.2},
                                    "duration": 1.2})

    def __init__(self, *, step_pressures: Annotated[tuple[float, ...], Unit("Pa")] =
                 (150e3, 0.0, 0.0),
                 payloads: Annotated[tuple[float, ...], Unit("kg")] = (0.006, 0.0125, 0.021),
                 settle: Seconds = 2.0, hold: Seconds = 4.0) -> None:
        if len(step_pressures) != 3 or min(step_pressures) < 0:
            raise ConfigError("expected three pressures >= 0 Pa", path="step_pressures")
        if not payloads or min(payloads) < 0:
            raise ConfigError("expected one or more payloads >= 0 kg", path="payloads")
        if not (settle > 0 and hold > 0):
            raise ConfigError("settle and hold must be > 0 s")
        self.step_pressures = np.array(step_pressures, dtype=float)
        self.payloads, self.settle, self.hold = tuple(payloads), settle, hold

    @property
    def duration(self) -> float:
        """How long the programme takes [s]."""
        return self.settle + 2 * self.hold + len(self.payloads) * self.hold

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        super().reset(rig, rng, plant, perception)
        if plant is None or "payload" not in plant.adjustable:
            raise ConfigError("soft-statics changes the payload: it needs the simulated "
                              "soft-manipulator plant")
        if rig.n_channels != 3:
            raise ConfigError(f"expected three chambers, the rig has {rig.n_channels} "
                              "valve channels")
        self._plant = plant
        self._loaded = -1
        self._phase = 0
        self._time = 0.0

    def _phase_at(self, t: float) -> int:
        """0 rest, 1 step, 2 back to zero, 3 + k payload k."""
        if t < self.settle:
            return 0
        return min(1 + int((t - self.settle) // self.hold), 2 + len(self.payloads))

    def direct(self, t: float) -> None:
        self._time = t
        self._phase = self._phase_at(t)
        k = self._phase - 3
        if k >= 0 and k != self._loaded:
            self._plant.adjust("payload", self.payloads[k])
            self._loaded = k

    reward_description = "0: an open-loop measurement has no goal"

    def reward(self, observation: Observation, reference: Reference,
               truth: Mapping[str, FloatArray]) -> float:
        return 0.0

    def reference_fields(self) -> tuple[Signal, ...]:
        return (pressure_field(self.rig, "the chambers' pressure step, sent open loop"),)

    def reference(self, t: float) -> Reference:
        on = self._phase_at(t) == 1
        return Reference(t=t, fields={"pressures": self.step_pressures if on
                                      else np.zeros(3)})

    @property
    def finished(self) -> bool:
        return self._time >= self.duration

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("phase", "1", "0 rest, 1 step, 2 released, 3 + k payload k"),)

    def diagnostics(self) -> Mapping[str, ArrayLike]:
        return {"phase": float(self._phase)}

    def metrics(self, log: RunLog) -> dict[str, float]:
        phase, tip = log["task.phase"], log["truth.tip_position"]
        out: dict[str, float] = {}
        rest = tip[phase == 0]
        step = phase == 1
        if len(rest) and step.any():
            start = rest[-1]
            travel = np.linalg.norm(tip[step] - start, axis=1)
            final = travel[-1]
            out["step_travel_mm"] = 1e3 * float(final)
            if final > 1e-6:  # a step too short to move the tip has no overshoot or settling
                out["step_overshoot_pct"] = 100.0 * float(travel.max() / final - 1.0)
                outside = np.nonzero(np.abs(travel - final) > 0.02 * final)[0]
                last = outside[-1] + 1 if outside.size else 0
                out["step_settling_s"] = float(log["t"][step][min(last, step.sum() - 1)]
                                               - log["t"][step][0])
        unloaded = tip[phase == 2]
        for k, mass in enumerate(self.payloads):
            loaded = tip[phase == 3 + k]
            value = 1e3 * float(np.linalg.norm(loaded[-1] - unloaded[-1])) \
                if len(loaded) and len(unloaded) else math.nan
            out[f"deflection_{mass * 1e3:g}g_mm"] = value
        return out

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        tip = 1e3 * log["truth.tip_position"]
        return [time_plot(directory / "tip.png", log["t"],
                          [("tip [mm]", [(axis, tip[:, i]) for i, axis in enumerate("xyz")]),
                           ("payload [g]", [("payload", 1e3 * log["truth.payload"])])],
                          title="the tip through the step and the payloads")]
