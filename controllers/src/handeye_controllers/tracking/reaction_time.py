"""Learning the reaction time by stochastic optimisation (seed 002, section 3.2).

The robot tracks the target with a reaction time RT; the *synchronicity* of a trial is the
sum of the distances between the end effector and the target over ``images`` consecutive
images. Each round measures the current RT and a stochastically perturbed one, each over
``repeats`` trials (their mean, because the timing is only partly reproducible), and keeps
the RT with the smaller cost for the next round. The first ``settle`` images after a change
of RT are not scored: the hand is still adjusting to it (0 when each trial starts at a
light detector, long after the change).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ReactionTimeSearch"]


class ReactionTimeSearch:
    """Stochastic search for the RT [s] that minimises the mean synchronicity [m].

    Parameters
    ----------
    initial : float
        RT to start from [s].
    rng : numpy.random.Generator
        Source of the perturbations.
    perturbation : float
        Standard deviation of a perturbation [s].
    rounds : int
        Comparisons of the current and a perturbed RT before the RT is fixed.
    images, repeats : int
        Images per trial and trials per RT.
    limits : (float, float)
        Range of RT tried [s].
    settle : int
        Images ignored after each change of RT.
    shrink : float
        Factor on the perturbation's spread after each round, in (0, 1]: large steps to get
        near the optimum, small ones to settle on it.
    """

    def __init__(self, initial: float, rng: np.random.Generator, *, perturbation: float = 0.05,
                 rounds: int = 20, images: int = 30, repeats: int = 4,
                 limits: tuple[float, float] = (0.0, 1.0), settle: int = 5,
                 shrink: float = 1.0) -> None:
        if perturbation <= 0 or rounds < 1 or images < 1 or repeats < 1:
            raise ValueError("expected perturbation > 0 s and rounds, images, repeats >= 1")
        if not 0 < shrink <= 1:
            raise ValueError(f"expected 0 < shrink <= 1, got {shrink}")
        self.shrink = shrink
        self.best = float(np.clip(initial, *limits))
        self.best_cost = np.inf
        self._rng, self.perturbation, self.rounds_left = rng, perturbation, rounds
        self.images, self.repeats, self.limits = images, repeats, limits
        self.candidate = self.best
        self._measuring_best = True
        self._trial: list[float] = []  # distances of the trial in progress [m]
        self._sums: list[float] = []  # synchronicity of each finished trial [m]
        self.settle, self._to_ignore = settle, settle
        self.history: list[tuple[float, float, float, float]] = []  # best, its cost, new, its

    @property
    def done(self) -> bool:
        return self.rounds_left == 0

    @property
    def current(self) -> float:
        """The RT to track with now [s]."""
        return self.best if self.done or self._measuring_best else self.candidate

    def record(self, distance: float) -> None:
        """One image: the end effector's distance from the target [m]."""
        if self.done:
            return
        if self._to_ignore > 0:
            self._to_ignore -= 1
            return
        self._trial.append(distance)
        if len(self._trial) < self.images:
            return
        self._sums.append(float(np.sum(self._trial)))
        self._trial = []
        if len(self._sums) < self.repeats:
            return
        cost = float(np.mean(self._sums))  # the mean synchronicity of the trials
        self._sums, self._to_ignore = [], self.settle
        if self._measuring_best:
            self.best_cost = cost
            step = self.perturbation * self._rng.standard_normal()
            self.candidate = float(np.clip(self.best + step, *self.limits))
            self._measuring_best = False
            return
        self.history.append((self.best, self.best_cost, self.candidate, cost))
        if cost < self.best_cost:
            self.best = self.candidate
        self.rounds_left -= 1
        self.perturbation *= self.shrink
        self._measuring_best = True

    @property
    def trial_running(self) -> bool:
        """Some images of a trial are recorded, but not all."""
        return bool(self._trial)

    def restart_trial(self) -> None:
        """Forget the trial in progress (e.g. when the target was lost); finished trials stay."""
        self._trial = []
