"""Any scenario as a ``gymnasium.Env``: its plant, task and perception, the agent the controller.

Each ``step`` is one tick of the run's :class:`~handeye_hal.session.Session` with the
agent in the controller's place: the action finishes the tick the last observation began
(*act*, *judge*, the reward from ``Task.reward``, *advance*), and the next tick's first
half (*direct*, *sense*, *perceive*, *refer*) is the next observation
(:mod:`~handeye_hal.gym.convert`). An episode ends when the task is
finished (``terminated``) or at the scenario's duration (``truncated``).

``reset(seed=s)`` starts the rig as ``handeye run`` would with scenario seed s (plant,
task and perception from that seed's streams); without a seed, the next seed of the
environment's own generator. Scenarios are the ordinary files or tables, so the same
``--set`` overrides change them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import EzPickle

from handeye_hal.gym.convert import ActionLayout, ObservationLayout
from handeye_hal.overrides import apply_overrides
from handeye_hal.registry import default_registry
from handeye_hal.rig import Rig, build
from handeye_hal.scenario import Scenario, load_scenario, parse_scenario
from handeye_hal.session import Session
from handeye_hal.types import Observation, Reference

__all__ = ["HandeyeEnv"]

IDLE = "handeye_hal.testing.fake_controllers:IdleController"
"""The scenario's controller is replaced by one that never acts: the agent acts."""


class HandeyeEnv(gym.Env[dict[str, np.ndarray], np.ndarray], EzPickle):
    """A scenario without its controller, as a Gymnasium environment.

    It pickles by its constructor's arguments (Gymnasium's ``EzPickle``): an unpickled
    environment is a fresh one of the same scenario, to be reset (a plant's native state,
    exudyn's among them, does not pickle).

    Parameters
    ----------
    scenario : path or mapping
        A scenario file, or its tables (as parsed TOML).
    overrides : sequence of str
        ``KEY=VALUE`` overrides, as ``handeye run --set``.
    joint_mode : "position" or "velocity"
        How joint actions are read, for robots with commandable joints.
    frames : bool
        Put the camera frame in the observation (``frame``, uint8).
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium's own convention)

    def __init__(self, scenario: str | Path | Mapping[str, Any],
                 overrides: Sequence[str] = (), joint_mode: str = "position",
                 frames: bool = False) -> None:
        EzPickle.__init__(self, scenario, tuple(overrides), joint_mode, frames)
        self.scenario = _scenario(scenario, overrides)
        self.joint_mode, self.frames = joint_mode, frames
        self.rig: Rig = build(self.scenario)
        try:
            self.actions = ActionLayout.of(self.rig.description, joint_mode)
            self.observations = ObservationLayout.of(
                self.rig.description, self.rig.task.reference_fields(), frames)
        except BaseException:
            self.rig.close()
            raise
        self.action_space = gym.spaces.Box(self.actions.low.astype(np.float32),
                                           self.actions.high.astype(np.float32),
                                           dtype=np.float32)
        spaces: dict[str, gym.spaces.Space[Any]] = {
            key: gym.spaces.Box(-np.inf, np.inf, shape, np.float32)
            for key, shape in self.observations.shapes.items()}
        if self.observations.frame_shape is not None:
            spaces["frame"] = gym.spaces.Box(0, 255, self.observations.frame_shape, np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)  # type: ignore[assignment]
        self.session = Session(self.rig, self.scenario.period, events=self.scenario.events)
        self._seeds = np.random.default_rng(self.scenario.seed)
        self._tick: tuple[Observation, Reference] | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self._seeds = np.random.default_rng(seed)
        run_seed = int(self._seeds.integers(2**31)) if seed is None else int(seed)
        self.session.reset(run_seed)
        observation = self._begin()
        return observation, {"t": self.session.t, "seed": run_seed}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool,
                                                dict[str, Any]]:
        if self._tick is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        command = self.actions.command(action)  # a bad action: refused, the tick still open
        self._tick = None  # a failed finish needs a reset(), as Gymnasium says
        record = self.session.finish(command)
        reward = float(self.rig.task.reward(record.observation, record.reference,
                                            record.truth))
        terminated = self.session.finished
        truncated = self.session.t >= self.scenario.duration - 1e-9
        return self._begin(), reward, terminated, truncated, {"t": self.session.t}

    def _begin(self) -> dict[str, np.ndarray]:
        """The next tick's first half (direct, sense, perceive, refer): the observation."""
        self._tick = self.session.begin()
        return self.observations.observe(*self._tick)

    def close(self) -> None:
        if getattr(self, "rig", None) is not None:
            self.rig.close()
            self.rig = None  # type: ignore[assignment]


def _scenario(scenario: str | Path | Mapping[str, Any], overrides: Sequence[str]) -> Scenario:
    """The scenario with its controller replaced by one that never acts (and publishes the
    signal family its task judges, with nothing in it)."""
    def parse(controller: str) -> Scenario:
        idle = [f"controller={controller}"]
        if isinstance(scenario, (str, Path)):
            return load_scenario(scenario, [*overrides, *idle])
        return parse_scenario(apply_overrides(dict(scenario), [*overrides, *idle]))

    parsed = parse(f'{{ name = "{IDLE}" }}')
    family = getattr(default_registry.load("tasks", parsed.task.name), "judges", None)
    if family is None:
        return parsed
    return parse(f'{{ name = "{IDLE}", family = "{family.name}" }}')
