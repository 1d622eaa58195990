"""``soft-explore``: the calibration set of seed 003 (section III-B, figure 4).

The chambers are driven to actuations drawn one after another, each held until the body
is at rest: a random walk of steps uniform in ±``step`` per chamber, reflected at the
pressure range, so the visited actuations spread uniformly over it, while successive ones
stay close enough for the scene to stay in view. With ``non_redundant`` every actuation
keeps one chamber at zero (eq. 15: the lowest is subtracted), the set the controller uses.

At every rest the task records a sample: the actuation a, the move Δa from the previous
rest, the image motion Δz of the scene over that move (the ``template`` perceiver's
frame-to-frame motion, summed: chained, as a controller sees it) and, from the simulator,
the true Δz and the tip's pose. ``data/explore.npz`` (numpy arrays, no pickles) and
``data/explore.json`` (what each array is, with units) hold them for the local-GPR
controller's pre-training.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError
from handeye_hal.perception import Perception
from handeye_hal.plant import Plant
from handeye_hal.plotting import xy_plot
from handeye_hal.references import pressure_field
from handeye_hal.runlog import RunLog
from handeye_hal.scene import ProjectsView, scene_as
from handeye_hal.signals import Signal
from handeye_hal.task import Task
from handeye_hal.types import Command, Observation, Reference, RigDescription
from handeye_hal.units import MetersPerSecond, Pascals, Seconds
from handeye_plants.softmanip.views import contact_sheet, hull_area

__all__ = ["ExploreTask"]

ARRAYS = {
    "t": ("s", "time of the sample (the end of its rest)"),
    "a": ("Pa", "actuation held, chambers 1-3 (N, 3)"),
    "da": ("Pa", "the move that led to it, a − previous a (N, 3)"),
    "dz": ("px", "image motion of the scene over the move, measured (N, 2); NaN: lost"),
    "dz_truth": ("px", "the same from the simulator (N, 2)"),
    "tip_position": ("m", "tip in the base frame at rest (N, 3)"),
    "tip_axis": ("1", "tip normal at rest (N, 3)"),
    "view_centre": ("m", "scene point at the image centre at rest (N, 2)"),
}


class ExploreTask(Task):
    """Random actuations held until rest; one sample per rest (seed 003, figure 4).

    Parameters
    ----------
    samples : int
        Rests to record (the paper: 3000); the run ends after the last.
    step : float
        Largest change of a chamber's pressure between rests [Pa].
    max_pressure : float or None
        Upper end of the explored range [Pa] (default: the valves' range).
    non_redundant : bool
        Keep one chamber at zero in every actuation (eq. 15).
    min_hold, max_hold : float
        Shortest and longest rest [s]; a rest ends when the tip is slower than
        ``settle_speed`` after ``min_hold``.
    settle_speed : float
        [m/s]
    perceiver : str
        Label of the ``template`` perceiver.
    """

    requires = frozenset({"valves", "camera"})
    plant = "soft-manipulator"
    conformance = MappingProxyType({
        "perception": {"scene": {"name": "template"}}, "duration": 1.0,
        "parameters": {"samples": 3, "min_hold": 0.1, "max_hold": 0.3}})

    def __init__(self, *, samples: int = 3000, step: Pascals = 40e3,
                 max_pressure: Pascals | None = None, non_redundant: bool = True,
                 min_hold: Seconds = 0.3, max_hold: Seconds = 3.0,
                 settle_speed: MetersPerSecond = 0.002, perceiver: str = "scene") -> None:
        if samples < 1:
            raise ConfigError(f"must be >= 1, got {samples}", path="samples")
        if not step > 0:
            raise ConfigError(f"must be > 0 Pa, got {step}", path="step")
        if not 0 < min_hold <= max_hold:
            raise ConfigError(f"expected 0 < min_hold <= max_hold, got {min_hold}, "
                              f"{max_hold}", path="min_hold")
        self.samples, self.step, self.max_pressure = samples, step, max_pressure
        self.non_redundant, self.perceiver = non_redundant, perceiver
        self.min_hold, self.max_hold, self.settle_speed = min_hold, max_hold, settle_speed

    def reset(self, rig: RigDescription, rng: np.random.Generator, plant: Plant | None,
              perception: Perception | None = None) -> None:
        super().reset(rig, rng, plant, perception)
        if rig.n_channels != 3:
            raise ConfigError(f"soft-explore drives three chambers; the rig has "
                              f"{rig.n_channels} valve channels")
        if self.perceiver not in rig.features:
            raise ConfigError(f"soft-explore reads the image motion of a `template` "
                              f"perceiver labelled {self.perceiver!r}; add "
                              f"[perception.{self.perceiver}] with name = \"template\"")
        self._plant = scene_as(plant, ProjectsView)  # the truth of the image motion, if any
        self._rng = rng
        self._high = min(self.max_pressure or math.inf, rig.pressure_range[1])
        self._a = np.zeros(3)
        self._previous_a = np.zeros(3)
        self._since = 0.0
        self._count = 0
        self._dz = np.zeros(2)
        self._lost = False
        self._sequence = -1
        self._tip: FloatArray | None = None
        self._anchor = self._view_centre()  # the scene point at the centre at the last rest
        self._out: dict[str, ArrayLike] = self._nothing(math.inf)
        self.views: list[tuple[float, np.ndarray]] = []

    reward_description = "0: exploration has no goal"

    def reward(self, observation: Observation, reference: Reference,
               truth: Mapping[str, FloatArray]) -> float:
        return 0.0

    def reference_fields(self) -> tuple[Signal, ...]:
        return (pressure_field(self.rig, "the actuation a held now, sent open loop"),)

    def reference(self, t: float) -> Reference:
        return Reference(t=t, fields={"pressures": self._a})

    def judge(self, observation: Observation, reference: Reference, command: Command,
              truth: Mapping[str, FloatArray]) -> None:
        t = observation.t
        frame = observation.frame
        if frame is not None and frame.sequence != self._sequence:
            self._sequence = frame.sequence
            motion = observation.features.get(self.perceiver, {}).get("motion")
            if motion is None or not np.all(np.isfinite(motion)):
                self._lost = True
            else:
                self._dz += motion
        tip = np.asarray(truth.get("tip_position", np.full(3, np.nan)))
        dt = self.rig.control_period
        speed = math.inf if self._tip is None else float(np.linalg.norm(tip - self._tip)) / dt
        self._tip = tip
        held = t - self._since
        self._out = self._nothing(speed)
        if held + 1e-9 >= self.max_hold or (held + 1e-9 >= self.min_hold and
                                            speed < self.settle_speed):
            self._record(t, held, frame)

    def _nothing(self, speed: float) -> dict[str, ArrayLike]:
        """This tick's signals when it records no sample."""
        return {"sample": math.nan, "actuation": self._a.copy(), "tip_speed": speed,
                "dz": np.full(2, np.nan), "dz_truth": np.full(2, np.nan), "rest": math.nan}

    def _record(self, t: float, held: float, frame: Any) -> None:
        truth_dz = np.full(2, np.nan)
        if self._plant is not None and np.all(np.isfinite(self._anchor)):
            truth_dz = self._plant.image_position(self._anchor)[0]
        self._out.update(sample=float(self._count), rest=held, dz_truth=truth_dz,
                         dz=np.full(2, np.nan) if self._lost else self._dz.copy())
        if frame is not None and len(self.views) < 6 and self._count % 10 == 0:
            self.views.append((t, frame.image))
        self._count += 1
        self._anchor = self._view_centre()
        self._dz, self._lost, self._since = np.zeros(2), False, t
        self._previous_a, self._a = self._a, self._next(self._a)

    def _next(self, a: FloatArray) -> FloatArray:
        """One step of the reflected random walk (then eq. 15's projection)."""
        a = a + self._rng.uniform(-self.step, self.step, 3)
        a = np.abs(a)  # reflect at 0 ...
        a = self._high - np.abs(self._high - a)  # ... and at the top
        a = np.clip(a, 0.0, self._high)
        return a - a.min() if self.non_redundant else a

    def _view_centre(self) -> FloatArray:
        return self._plant.view_point((0.0, 0.0)) if self._plant else np.full(2, np.nan)

    @property
    def finished(self) -> bool:
        return self._count >= self.samples

    def signals(self) -> tuple[Signal, ...]:
        xy, chambers = ("x", "y"), ("chamber1", "chamber2", "chamber3")
        return (Signal("sample", "1", "index of the sample recorded at this tick (NaN: none)"),
                Signal("actuation", "Pa", "the actuation held", (3,), chambers),
                Signal("tip_speed", "m/s", "the tip's speed (truth)"),
                Signal("rest", "s", "how long the sample's rest lasted (NaN: no sample)"),
                Signal("dz", "px", "image motion over the move, measured (NaN: lost or no "
                       "sample)", (2,), xy),
                Signal("dz_truth", "px", "the same from the simulator", (2,), xy))

    def diagnostics(self) -> Mapping[str, ArrayLike]:
        return self._out

    # -- results ------------------------------------------------------------------------
    @staticmethod
    def _samples(log: RunLog) -> dict[str, FloatArray]:
        at = np.isfinite(log["task.sample"])
        a = log["task.actuation"][at]
        previous = np.vstack([np.zeros((1, 3)), a[:-1]])
        return {"t": log["t"][at], "a": a, "da": a - previous, "dz": log["task.dz"][at],
                "dz_truth": log["task.dz_truth"][at],
                "tip_position": log["truth.tip_position"][at],
                "tip_axis": log["truth.tip_axis"][at],
                "view_centre": log["truth.view_centre"][at], "rest": log["task.rest"][at]}

    def metrics(self, log: RunLog) -> dict[str, float]:
        s = self._samples(log)
        n = len(s["t"])
        valid = np.all(np.isfinite(s["dz"]), axis=1)
        error = np.linalg.norm(s["dz"] - s["dz_truth"], axis=1)
        error = error[np.isfinite(error)]
        bend = np.degrees(np.arccos(np.clip(s["tip_axis"][:, 2], -1, 1)))
        return {"samples": float(n),
                "valid_fraction": float(valid.mean()) if n else math.nan,
                "dz_error_px": float(np.mean(error)) if error.size else math.nan,
                "dz_error_p95_px": float(np.percentile(error, 95)) if error.size else math.nan,
                "rest_median_s": float(np.median(s["rest"])) if n else math.nan,
                "bend_max_deg": float(np.max(bend)) if n else math.nan,
                "workspace_cm2": 1e4 * hull_area(s["view_centre"])}

    def write_data(self, log: RunLog, directory: Path) -> list[Path]:
        s = self._samples(log)
        directory.mkdir(parents=True, exist_ok=True)
        data, meta = directory / "explore.npz", directory / "explore.json"
        np.savez(data, **{k: s[k] for k in ARRAYS})  # type: ignore[arg-type]
        meta.write_text(json.dumps({"arrays": {k: {"unit": u, "meaning": m}
                                               for k, (u, m) in ARRAYS.items()},
                                    "samples": len(s["t"]),
                                    "load": "numpy.load(path, allow_pickle=False)"},
                                   indent=2) + "\n")
        return [data, meta]

    def plot(self, log: RunLog, directory: Path) -> list[Path]:
        s = self._samples(log)
        tip, view = 1e3 * s["tip_position"], 1e3 * s["view_centre"]
        written = [xy_plot(directory / "tip_positions.png",
                           [("tip at each rest", tip[:, 0], tip[:, 1])],
                           title="tip positions at rest, seen along the body's axis",
                           xlabel="x [mm]", ylabel="y [mm]", equal=True),
                   xy_plot(directory / "workspace.png",
                           [("image centre on the scene", view[:, 0], view[:, 1])],
                           title="the scene points at the image centre (the sampled "
                                 "workspace)", xlabel="x [mm]", ylabel="y [mm]", equal=True)]
        if self.views:
            written.append(contact_sheet(directory / "camera_views.png", self.views))
        return written
