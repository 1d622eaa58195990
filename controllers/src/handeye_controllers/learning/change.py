"""Detecting that the plant changed, from the prediction errors of a learner.

A learner that has converged predicts each new sample about as well as it fits its old
ones. When the plant changes (a payload is picked up, a tube is replaced), the new samples
contradict the learned mapping everywhere at once, and the squared prediction error of the
newest samples jumps far above its long-run level. :class:`ChangeDetector` compares a fast
and a slow exponentially weighted mean of that error; once the fast one exceeds the slow
one ``ratio`` times, a change is reported and the samples stored before it can be
dropped: they describe a plant that is no longer there, and the bins would otherwise hold
them, contradicting the new ones, wherever the plant no longer goes (thesis 4.2.4's reason
for several learners is to adapt without forgetting what stays true; after a detected change
nothing old stays true).
"""

from __future__ import annotations

__all__ = ["ChangeDetector"]


class ChangeDetector:
    """Report a jump of the squared prediction error of new samples.

    Parameters
    ----------
    fast, slow : int
        Time constants of the two running means, in samples (fast < slow).
    ratio : float
        Report a change when the fast mean exceeds ``ratio`` × the slow one.
    settle : int
        Samples to wait, at the start and after each change, before reporting: the slow
        mean must first describe a learner that has converged.
    """

    def __init__(self, fast: int = 25, slow: int = 1000, ratio: float = 8.0,
                 settle: int = 1500) -> None:
        if not 1 <= fast < slow:
            raise ValueError(f"expected 1 <= fast < slow, got fast={fast}, slow={slow}")
        if ratio <= 1 or settle < 0:
            raise ValueError(f"expected ratio > 1 and settle >= 0, got {ratio}, {settle}")
        self.fast, self.slow, self.ratio, self.settle = fast, slow, ratio, settle
        self.changes = 0
        self.reset()

    def reset(self) -> None:
        """Forget the error history (the next ``settle`` samples report nothing)."""
        self._fast_mean = self._slow_mean = 0.0
        self._seen = 0

    def update(self, squared_error: float) -> bool:
        """Add one new sample's squared prediction error; True when a change is detected."""
        self._seen += 1
        a, b = 1.0 / min(self._seen, self.fast), 1.0 / min(self._seen, self.slow)
        self._fast_mean += a * (squared_error - self._fast_mean)
        self._slow_mean += b * (squared_error - self._slow_mean)
        if self._seen < self.settle or self._fast_mean <= self.ratio * self._slow_mean:
            return False
        self.changes += 1
        self.reset()
        return True
