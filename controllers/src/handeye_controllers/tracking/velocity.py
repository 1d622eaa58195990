"""Optimising the velocity scaling factor λ (seed 002, section 3.3, eq. 7).

For each candidate λ the robot starts ``trials`` reaching movements from random places; the
grasping time T_grasp of a trial is the first time at which the hand is within a tolerance
of the target in several consecutive images. The chosen λ minimises
``J = α·mean(T_grasp) + λ``: fast reaching against smooth (slow) motion. A trial that does
not grasp within the timeout counts with the timeout as its time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["LambdaResult", "VelocityScaleSearch"]


@dataclass
class LambdaResult:
    """The trials of one λ: grasping times [s] (the timeout for a miss) and misses."""

    scale: float
    times: list[float] = field(default_factory=list)
    misses: int = 0

    def cost(self, alpha: float) -> float:
        """J = α·mean(T_grasp) + λ (α in 1/s)."""
        return alpha * float(np.mean(self.times)) + self.scale


class VelocityScaleSearch:
    """Try every candidate λ ``trials`` times, then keep the one with the smallest J.

    Parameters
    ----------
    candidates : sequence of float
        λ values to try [1], each > 0.
    trials : int
        Reaching movements per λ (10 in the paper).
    alpha : float
        Weight of the mean grasping time in J [1/s].
    timeout : float
        Longest trial [s]; a trial without a grasp counts as this long.
    """

    def __init__(self, candidates: Sequence[float], *, trials: int = 10, alpha: float = 1.0,
                 timeout: float = 10.0) -> None:
        if not candidates or min(candidates) <= 0 or trials < 1 or alpha <= 0 or timeout <= 0:
            raise ValueError("expected candidates > 0, trials >= 1, alpha > 0 and timeout > 0")
        self.results = [LambdaResult(float(c)) for c in candidates]
        self.trials, self.alpha, self.timeout = trials, alpha, timeout
        self._index = 0

    @property
    def done(self) -> bool:
        return self._index >= len(self.results)

    @property
    def current(self) -> float:
        """The λ of the next or running trial; the chosen λ once done."""
        return self.best if self.done else self.results[self._index].scale

    @property
    def best(self) -> float:
        tried = [r for r in self.results if r.times]
        if not tried:
            return self.results[0].scale
        return min(tried, key=lambda r: r.cost(self.alpha)).scale

    def record(self, grasp_time: float | None) -> None:
        """The end of a trial: its grasping time [s], or None for a miss."""
        if self.done:
            return
        result = self.results[self._index]
        if grasp_time is None or grasp_time > self.timeout:
            result.misses += 1
            grasp_time = self.timeout
        result.times.append(grasp_time)
        if len(result.times) >= self.trials:
            self._index += 1
