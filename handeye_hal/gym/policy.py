"""``policy``: a policy callable (observation dict → action vector) as a controller.

The reverse of the Gymnasium adapter: a policy trained (or scripted) on ``HandeyeEnv``
drives any rig through the HAL unchanged, a simulated plant or the CAN drivers, because
it sees the same observation dict and gives the same action vector
(:mod:`~handeye_hal.gym.convert`). The policy is named ``"module:attribute"``; a class
(or any callable returning the policy) is called with ``options`` as keyword arguments
and the rig's :class:`~handeye_hal.gym.convert.ActionLayout`, once, in the first reset.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from handeye_hal.controller import Controller
from handeye_hal.errors import ConfigError, UsageError
from handeye_hal.gym.convert import ActionLayout, ObservationLayout
from handeye_hal.references import JOINT_SLOTS
from handeye_hal.signals import Signal
from handeye_hal.types import Command, Observation, Reference, RigDescription

__all__ = ["PolicyController", "load_policy"]

Policy = Callable[[Mapping[str, np.ndarray]], np.ndarray]


def load_policy(name: str) -> Any:
    """The object ``"module:attribute"`` names."""
    module, _, attribute = name.partition(":")
    if not module or not attribute:
        raise ConfigError(f"expected 'module:attribute', got {name!r}", path="policy")
    try:
        found = getattr(importlib.import_module(module), attribute)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"cannot load the policy {name!r}: {exc}", path="policy") from exc
    if not callable(found):
        raise ConfigError(f"{name!r} is not callable", path="policy")
    return found


class PolicyController(Controller):
    """Runs a policy on the observation dict of the Gymnasium adapter.

    Parameters
    ----------
    policy : str
        ``"module:attribute"``: a factory ``(layout, **options) -> policy``, where a policy
        maps the observation dict to the action vector.
    options : table
        Keyword arguments of the factory.
    joint_mode : "position" or "velocity"
        As for the environment.
    """

    conformance = MappingProxyType({"parameters": {
        "policy": "handeye_hal.gym.policies:HoldPolicy"}})

    def __init__(self, rig: RigDescription, *, policy: str,
                 options: Mapping[str, Any] | None = None,
                 joint_mode: str = "position") -> None:
        super().__init__(rig)
        self.factory = load_policy(policy)
        self.options = dict(options or {})
        self.actions = ActionLayout.of(rig, joint_mode)
        self._policy: Policy | None = None
        self._layout: ObservationLayout | None = None

    def reset(self, rng: np.random.Generator) -> None:
        if self._policy is None:
            try:
                policy = self.factory(self.actions, **self.options)
            except TypeError as exc:
                raise ConfigError(f"the policy factory refused its options: {exc}",
                                  path="options") from exc
            if not callable(policy):
                raise ConfigError(f"the policy factory gave {type(policy).__name__}, not a "
                                  "policy: expected a factory (layout, **options) -> "
                                  "policy(observation) -> action", path="policy")
            self._policy = policy
        self._layout = None

    def step(self, observation: Observation, reference: Reference) -> Command:
        if self._policy is None:
            raise UsageError("PolicyController: no policy yet: call reset() before step()")
        if self._layout is None:  # the reference fields are known with the first one
            self._layout = ObservationLayout.of(self.rig, _given_fields(reference),
                                                frames=False)
        action = self._policy(self._layout.observe(observation, reference))
        return self.actions.command(np.asarray(action, dtype=float))


def _given_fields(reference: Reference) -> tuple[Signal, ...]:
    """The fields ``reference`` carries, by name and shape (the layout needs no units)."""
    joints = [Signal(name, "", "", value.shape) for name in JOINT_SLOTS
              if (value := getattr(reference, name)) is not None]
    return (*joints, *(Signal(name, "", "", np.shape(value))
                       for name, value in reference.fields.items()))
