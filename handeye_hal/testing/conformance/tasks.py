"""Conformance check of a :class:`~handeye_hal.Task`, in the runner's own loop.

The task runs in a short scenario on its plant (``Task.plant``) or on a fake rig with the
roles it ``requires``, under a controller that sends nothing. The class attribute
``conformance`` (a mapping) may give ``perception`` (label -> perceiver table),
``parameters`` (values for a quicker check), ``duration`` and ``period`` [s].
"""

from __future__ import annotations

import functools
import json
import math
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from handeye_hal.params import bind_parameters
from handeye_hal.registry import Registry, default_registry
from handeye_hal.rig import Rig, assemble, seed_streams
from handeye_hal.session import Session
from handeye_hal.signal_families import SignalFamily
from handeye_hal.task import Task
from handeye_hal.testing.conformance.controllers import perception_for, rig_for
from handeye_hal.testing.conformance.report import Report, require
from handeye_hal.testing.fake_controllers import IdleController

__all__ = ["check_task"]

IDLE = "handeye_hal.testing.fake_controllers:IdleController"


def _target(factory: Callable[..., Task]) -> str:
    return f"{factory.__module__}:{factory.__qualname__}"


def _scenario(factory: Callable[..., Task], params: Mapping[str, Any],
              spec: Mapping[str, Any]) -> dict[str, Any]:
    plant_name = getattr(factory, "plant", None)
    if isinstance(plant_name, str):
        plant = {"name": plant_name, **dict(getattr(factory, "plant_parameters", {}))}
    else:
        requires: frozenset[str] = getattr(factory, "requires", frozenset())
        plant = {"name": "fake-arm", "joints": 3, "valves": "valves" in requires,
                 "camera": "camera" in requires, "gripper": "gripper" in requires}
    raw: dict[str, Any] = {
        "name": "conformance", "seed": 1, "duration": float(spec.get("duration", 2.0)),
        "period": float(spec.get("period", 0.02)), "plant": plant,
        "controller": _idle(factory), "task": {"name": _target(factory), **params},
        "recording": {"plots": True}}
    if spec.get("perception"):
        raw["perception"] = {k: dict(v) for k, v in spec["perception"].items()}
    return raw


def _judged(factory: Callable[..., Task]) -> str | None:
    """The name of the signal family the task judges (the idle controller publishes it)."""
    family: SignalFamily | None = getattr(factory, "judges", None)
    return family.name if family is not None else None


def _idle(factory: Callable[..., Task]) -> dict[str, Any]:
    family = _judged(factory)
    return {"name": IDLE} if family is None else {"name": IDLE, "family": family}


def check_task(factory: Callable[..., Task], params: dict[str, Any] | None = None,
               registry: Registry | None = None) -> Report:
    """Check a :class:`Task`: it runs in the loop, publishes its declared signals, its
    metrics come from the log alone (``handeye metrics`` gives the same), it plots, its
    reward (if it declares one) is finite, and the same seed gives the same references,
    signals and rewards (another seed other ones, if it draws random numbers)."""
    from handeye_hal.rescore import rescore
    from handeye_hal.runner import run_scenario
    from handeye_hal.scenario import parse_scenario

    registry = registry or default_registry
    spec: Mapping[str, Any] = getattr(factory, "conformance", {})
    params = {**(params or {}), **dict(spec.get("parameters", {}))}
    report = Report(f"task {getattr(factory, '__name__', factory)!s}")
    with tempfile.TemporaryDirectory() as tmp:
        result = None
        with report.check("runs in the loop and publishes its declared signals"):
            scenario = parse_scenario(_scenario(factory, params, spec), registry=registry)
            result = run_scenario(scenario, Path(tmp) / "run", progress=False,
                                  registry=registry)
            require(result.status == "completed", f"the run ended {result.status}")
            declared = json.loads((Path(tmp) / "run" / "log.columns.json").read_text())
            names = {s["name"] for s in declared["signals"]}
            task = factory(**bind_parameters(factory, params, path="task"))
            missing = [f"task.{s.name}" for s in task.signals() if f"task.{s.name}" not in names]
            require(not missing, f"declared but not recorded: {missing}")
        if result is not None:
            with report.check("metrics are floats from the log alone (handeye metrics)"):
                require(all(isinstance(v, float) for v in result.metrics.values()),
                        "a metric is not a float")
                again = rescore(Path(tmp) / "run", write=False, registry=registry)
                require(_equal(again, result.metrics),
                        f"rescoring gave {again}, the run {result.metrics}")
            with report.check("plots are written"):
                require((Path(tmp) / "run" / "plots").is_dir(), "no plots/ directory")
    _seed_checks(report, factory, params, spec)
    return report


def _equal(a: Mapping[str, float], b: Mapping[str, float]) -> bool:
    return a.keys() == b.keys() and all(
        (math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k] for k in a)


def _references(factory: Callable[..., Task], params: Mapping[str, Any],
                spec: Mapping[str, Any], seed: int) -> tuple[list[np.ndarray], bool]:
    """A few ticks of a session on a fresh plant under a controller that sends nothing;
    the references, signals, ground truth and rewards seen, and whether the task drew
    from its rng."""
    plant_name = getattr(factory, "plant", None)
    if isinstance(plant_name, str):
        plant_factory = default_registry.load("plants", plant_name)
        values = dict(getattr(factory, "plant_parameters", {}))
        plant = plant_factory(**bind_parameters(plant_factory, values, path=plant_name))
    else:
        plant = rig_for(getattr(factory, "requires", frozenset()))
    period = float(spec.get("period", 0.02))
    seen: list[np.ndarray] = []
    rig: Rig | None = None
    try:
        plant.reset(7)
        rig = assemble(plant, plant.devices, perception_for(spec.get("perception", {})),
                       period, functools.partial(IdleController, family=_judged(factory)),
                       lambda: factory(**bind_parameters(factory, dict(params), path="task")),
                       seed)
        task = rig.task
        untouched = np.random.default_rng(seed_streams(seed)["task"])
        session = Session(rig, period)
        for i in range(20):
            record = session.step()  # the idle controller: the task's scene as it set it up
            reference = record.reference
            parts = [getattr(reference, k) for k in ("q", "dq", "ddq")]
            parts += list(reference.fields.values())
            parts += [v for k, v in record.values.items()
                      if k.startswith(("task.", "truth."))]
            if type(task).reward is not Task.reward:  # (only the Gymnasium adapter needs one)
                reward = float(task.reward(record.observation, record.reference,
                                           record.truth))
                require(math.isfinite(reward), f"reward {reward} at tick {i}")
                parts.append(reward)
            seen.append(np.concatenate([np.zeros(0)] + [np.ravel(p) for p in parts
                                                        if p is not None]))
        drew = json.dumps(rig.rngs["task"].bit_generator.state, sort_keys=True) != \
            json.dumps(untouched.bit_generator.state, sort_keys=True)
    finally:
        if rig is not None:
            rig.close()
        else:
            plant.close()
    return seen, drew


def _seed_checks(report: Report, factory: Callable[..., Task], params: Mapping[str, Any],
                 spec: Mapping[str, Any]) -> None:
    def same(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
        return len(a) == len(b) and all(np.array_equal(x, y, equal_nan=True)
                                        for x, y in zip(a, b, strict=True))

    with report.check("same seed, same references and signals"):
        first, drew = _references(factory, params, spec, 1)
        require(same(first, _references(factory, params, spec, 1)[0]),
                "two resets with seed 1 differ")
    with report.check("another seed, other references (if it draws random numbers)"):
        other, _ = _references(factory, params, spec, 2)
        if drew:
            require(not same(first, other), "draws random numbers, but seeds 1 and 2 gave "
                    "the same references and signals")
        else:
            require(same(first, other), "draws no random numbers, yet seeds 1 and 2 differ")
