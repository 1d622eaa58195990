"""One controller, several rigs: shadows beside the primary rig (Simderella's connel).

"Outgoing data is broadcast to every connected robot, incoming data is read from the one
that connected first" (thesis, appendix E). A scenario's ``[[shadows]]`` are rigs (a
plant, drivers, or both) that get everything the primary rig gets: the controller's
commands, the task's scene changes and the scenario's events (through :class:`Broadcast`,
the plant the task and the events see), the plant's step. The controller observes the
primary only. Each tick every shadow is sensed and perceived as the primary is, and its
divergence from the primary is logged (``shadow.<name>.*``: joint angles, pressures, image
features, the poses' positions), scored (:func:`shadow_metrics`) and plotted.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_hal.driver import Driver
from handeye_hal.perception import Perception
from handeye_hal.plant import LINK_PREFIX, Adjustable, DeviceSet, Plant, Steppable
from handeye_hal.runlog import RunLog
from handeye_hal.scene import offered
from handeye_hal.signals import Signal
from handeye_hal.types import Attention, Frame, Observation

__all__ = ["Broadcast", "Shadow", "shadow_metrics", "shadow_plot", "shadow_signals",
           "shadow_values"]


@dataclass
class Shadow:
    """A rig driven beside the primary one."""

    name: str
    plant: Plant | None
    drivers: list[Driver]
    devices: DeviceSet
    perception: Perception
    observation: Observation | None = field(default=None, repr=False)
    """What it sensed and perceived this tick (set in the session's *sense* step)."""

    def steppables(self) -> list[Steppable]:
        plant: list[Steppable] = [self.plant] if self.plant else []
        return plant + [d for d in self.drivers if isinstance(d, Steppable)]

    def closers(self) -> list[Callable[[], None]]:
        return [*(d.close for d in self.drivers),
                *(device.close for device in self.devices.present().values()),
                *([self.plant.close] if self.plant else [])]

    def sense(self, t: float, attention: Mapping[str, Attention]) -> None:
        observation = self.devices.observe(t)
        features = self.perception(observation.frame, attention)
        self.observation = dataclasses.replace(observation, features=features) if features \
            else observation


class Broadcast(Plant):
    """The primary plant as tasks and events see it: what they read comes from the
    primary; what they change (the object, the robot, an adjustable quantity, a state,
    a reset) is changed in every shadow's plant too. Stepped, it steps the primary only
    (each shadow's plant is stepped as its own)."""

    def __init__(self, primary: Plant, others: Sequence[Plant]) -> None:
        self.primary, self.others = primary, list(others)
        self.scene = primary.scene
        self.adjustable: Mapping[str, Adjustable] = primary.adjustable
        self.truth_waits_for_step = primary.truth_waits_for_step
        self.described_at_connection = primary.described_at_connection

    @property
    def time(self) -> float:
        return self.primary.time

    @property
    def devices(self) -> DeviceSet:
        return self.primary.devices

    @property
    def stochastic(self) -> bool:
        return self.primary.stochastic

    def reset(self, seed: int | None = None) -> None:
        for plant in (self.primary, *self.others):
            plant.reset(seed)

    def step(self, dt: float) -> None:
        self.primary.step(dt)

    def get_state(self) -> Mapping[str, FloatArray]:
        return self.primary.get_state()

    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        for plant in (self.primary, *self.others):
            plant.set_state(state)

    def signals(self) -> tuple[Signal, ...]:
        return self.primary.signals()

    def truth(self) -> dict[str, FloatArray]:
        return self.primary.truth()

    def poses(self) -> dict[str, FloatArray]:
        return self.primary.poses()

    def report(self) -> dict[str, Any]:
        return self.primary.report()

    def adjust(self, name: str, value: float) -> None:
        self.primary.adjust(name, value)
        for plant in self.others:
            if name in plant.adjustable:
                plant.adjust(name, value)

    def _every(self, method: str, *args: Any) -> Any:
        """The scene change on the primary, then on every shadow plant that offers it (a
        shadow without it keeps its scene: its divergence shows that)."""
        result = getattr(self.primary, method)(*args)
        for plant in self.others:
            if method in offered(plant):
                getattr(plant, method)(*args)
        return result

    def place_object(self, x: float, y: float) -> None:
        self._every("place_object", x, y)

    def place_robot(self, q: FloatArray, dq: FloatArray | None = None,
                    acceleration: FloatArray | None = None) -> None:
        self._every("place_robot", q, dq, acceleration)

    def place_hand(self, position: FloatArray) -> None:
        self._every("place_hand", position)

    def render_view(self) -> Frame:
        return self.primary.render_view()  # type: ignore[attr-defined]

    def view_point(self, pixel: tuple[float, float]) -> FloatArray:
        return self.primary.view_point(pixel)  # type: ignore[attr-defined]

    def image_position(self, points: FloatArray) -> FloatArray:
        return self.primary.image_position(points)  # type: ignore[attr-defined]

    def close(self) -> None:
        self.primary.close()


def shadow_signals(shadows: Sequence[Shadow], primary: DeviceSet,
                   features: Sequence[Signal], poses: Sequence[str]) -> tuple[Signal, ...]:
    """The divergence signals: per shadow, its joint angles, pressures, every perceived
    feature and every pose's position minus the primary's (the arm's links, ``link/...``,
    left out). ``features`` are the primary
    perception's qualified declarations (``features.<label>.<name>``), ``poses`` the
    primary plant's pose names."""
    out = []
    for shadow in shadows:
        prefix = f"shadow.{shadow.name}"
        robot, valves = primary.robot, primary.valves
        if robot is not None and shadow.devices.robot is not None:
            unit = robot.joint_units[0] if len(set(robot.joint_units)) == 1 else \
                ",".join(robot.joint_units)
            out.append(Signal(f"{prefix}.q", unit, "its joint positions minus the primary's",
                              (robot.n_joints,), robot.joint_names))
        if valves is not None and shadow.devices.valves is not None:
            out.append(Signal(f"{prefix}.p", "Pa", "its pressures minus the primary's",
                              (valves.n_channels,), valves.channel_names))
        for signal in features:
            if signal.unit == "1":  # flags and counts: no divergence to speak of
                continue
            out.append(Signal(f"{prefix}.{signal.name}", signal.unit,
                              f"its {signal.description} minus the primary's", signal.shape,
                              signal.labels))
        for pose in poses if shadow.plant is not None else ():
            if pose.startswith(LINK_PREFIX):  # the arm's drawing: its tool and camera say it
                continue
            out.append(Signal(f"{prefix}.pose.{pose}", "m", f"distance of its {pose} from the "
                              "primary's"))
    return tuple(out)


def shadow_values(shadows: Sequence[Shadow], primary: Observation,
                  primary_poses: Mapping[str, FloatArray],
                  wanted: frozenset[str]) -> dict[str, Any]:
    """This tick's divergence values of the declared feature divergences ``wanted`` and
    the joints, pressures and poses (see :func:`shadow_signals`)."""
    values: dict[str, Any] = {}
    for shadow in shadows:
        seen = shadow.observation
        if seen is None:
            continue
        prefix = f"shadow.{shadow.name}"
        if primary.joints is not None and seen.joints is not None:
            values[f"{prefix}.q"] = seen.joints.q - primary.joints.q
        if primary.pressures is not None and seen.pressures is not None:
            values[f"{prefix}.p"] = seen.pressures.p - primary.pressures.p
        for label, found in primary.features.items():
            theirs = seen.features.get(label, {})
            for key, value in found.items():
                name = f"{prefix}.features.{label}.{key}"
                if name not in wanted:
                    continue
                other = theirs.get(key)
                values[name] = (
                    np.asarray(other, float) - np.asarray(value, float)) if other is not None \
                    else np.full(np.shape(value), math.nan)
        if shadow.plant is not None and primary_poses:
            theirs = shadow.plant.poses()
            for name, pose in primary_poses.items():
                if name.startswith(LINK_PREFIX):
                    continue
                other = theirs.get(name)
                values[f"{prefix}.pose.{name}"] = math.nan if other is None else float(
                    np.linalg.norm(np.asarray(other)[:3, 3] - np.asarray(pose)[:3, 3]))
    return values


def shadow_metrics(log: RunLog) -> dict[str, float]:
    """Per shadow: the RMS and largest divergence of its joints (``shadow_<name>_q_rms``,
    ``_q_max`` [rad or m]), pressures [Pa], poses [m] and, for each feature, its RMS."""
    out: dict[str, float] = {}
    for name in log:
        if not name.startswith("shadow."):
            continue
        _, shadow, what = name.split(".", 2)
        values = np.asarray(log[name], dtype=float)
        finite = values[np.isfinite(values)]
        if finite.size == 0:
            continue
        key = f"shadow_{shadow}_{what.replace('.', '_')}"
        out[f"{key}_rms"] = float(np.sqrt(np.mean(finite ** 2)))
        out[f"{key}_max"] = float(np.max(np.abs(finite)))
    return out


def shadow_plot(log: RunLog, directory: Path, title: str) -> list[Path]:
    """``shadows.png``: each shadow's joint (deg or m), pressure (kPa) and pose divergence."""
    from handeye_hal.plotting import time_plot

    names = [n for n in log if n.startswith("shadow.") and
             (n.endswith(".q") or n.endswith(".p") or ".pose." in n)]
    if not names or log.rows == 0:
        return []
    panels = []
    for name in names:
        signal, values = log.signal(name), np.asarray(log[name], dtype=float)
        values = values.reshape(len(values), -1)
        scale, unit = (180 / math.pi, "deg") if signal.unit == "rad" else \
            (1e-3, "kPa") if signal.unit == "Pa" else (1.0, signal.unit)
        labels = signal.labels or (name.split(".")[-1],)
        panels.append((f"{name} [{unit}]", [(label, scale * values[:, k])
                                            for k, label in enumerate(labels)]))
    return [time_plot(directory / "shadows.png", log["t"], panels,
                      title=f"{title}: shadows minus the primary")]
