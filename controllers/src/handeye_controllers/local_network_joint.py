"""What the local-network controller keeps per joint, and its learned state as arrays.

:class:`JointLearning` holds one joint's estimators, learner bank, valve-lag model, change
detector and history; :func:`joint_arrays` and :func:`restore_joints` turn the learned
part of all joints into the named arrays of a saved state (``j{j}.valve``, and joint j's
bank under the prefix ``j{j}.``: ``j{j}.l{k}.weights|x|y|quality``) and back, checking
every array before anything changes.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from handeye_controllers.learning.bank import LearnerBank
from handeye_controllers.learning.change import ChangeDetector
from handeye_controllers.learning.derivatives import PolynomialDerivatives
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.storage import expect
from handeye_controllers.learning.valve_lag import ValveLag
from handeye_hal.arrays import FloatArray
from handeye_hal.errors import ConfigError

__all__ = ["HistoryRow", "N_INPUTS", "JointLearning", "joint_arrays", "restore_joints"]

N_INPUTS = 7
"""Network inputs: (p1, θ, θ', θ'') now and (θ, θ', θ'') one period later, scaled."""


@dataclass(slots=True)
class HistoryRow:
    """One tick of a joint: time [s], measured angle [rad], agonist pressure and the
    set-point sent (both scaled to [-1, 1]; the set-point NaN until it is sent)."""

    t: float
    theta: float
    pressure: float
    command: float = math.nan


class JointLearning:
    """Everything one joint's controller keeps: estimators, learners, history."""

    def __init__(self, bank: LearnerBank, window: int, half_window: int) -> None:
        self.bank = bank
        self.derivatives = PolynomialDerivatives(window=window, degree=2)
        # the last 2h+1 ticks, for centred estimates
        self.history: deque[HistoryRow] = deque(maxlen=2 * half_window + 1)
        self.previous_centre: FloatArray | None = None  # scaled state at the centre, one tick ago
        self.valve = ValveLag()
        self.change = ChangeDetector()

    def forget_if_changed(self, network: Network, x: FloatArray, y: FloatArray) -> bool:
        """Feed the change detector the new sample's prediction error (before the sample is
        learned); on a change, the bank forgets its samples."""
        weights = self.bank.driving.published  # what drove the last tick
        predicted = network.forward(weights, x[None, :])[0]
        if not self.change.update(float(np.sum((y - predicted) ** 2))):
            return False
        self.bank.forget()
        return True


def joint_arrays(joints: Sequence[JointLearning]) -> dict[str, FloatArray]:
    """The learned part of every joint: valve-lag sums, and its bank's weights and samples."""
    arrays: dict[str, FloatArray] = {}
    for j, joint in enumerate(joints):
        arrays[f"j{j}.valve"] = np.array(joint.valve.sums)
        arrays.update(joint.bank.arrays(prefix=f"j{j}."))
    return arrays


def restore_joints(joints: Sequence[JointLearning], arrays: Mapping[str, FloatArray],
                   where: str) -> None:
    """Put saved :func:`joint_arrays` back; raise :class:`ConfigError` naming ``where`` on
    a missing or misshapen array, before anything changes."""
    valves = [expect(arrays, f"j{j}.valve", (2,), where) if f"j{j}.valve" in arrays
              else None for j in range(len(joints))]  # absent in older states
    for j, sums in enumerate(valves):
        if sums is not None and not (np.all(np.isfinite(sums)) and sums[1] >= 0):
            raise ConfigError(f"{where}: j{j}.valve must be two finite sums with "
                              f"Σx² >= 0, got {sums.tolist()}")
    states = [joint.bank.read_state(arrays, where, prefix=f"j{j}.")
              for j, joint in enumerate(joints)]
    for joint, sums, state in zip(joints, valves, states, strict=True):
        if sums is not None:
            joint.valve.restore(*sums)
        joint.bank.restore(state)
