"""A run's time series by declared signal: ``log["q"]`` has shape (N, n_joints).

:class:`RunLog` is what tasks compute metrics from and what
:func:`handeye_hal.recording.load_log` returns for a finished run directory. A view
restricted to the signals a task may read (:meth:`RunLog.visible_to`) refuses any other,
so an undeclared dependency between plug-ins fails loudly instead of silently.

>>> from handeye_hal.signals import Signal
>>> log = RunLog([Signal("t", "s", "time"), Signal("q", "rad", "joints", shape=(2,))],
...              np.array([[0.0, 1.0, 2.0], [0.1, 1.5, 2.5]]))
>>> log["q"].shape, log["t"].tolist()
((2, 2), [0.0, 0.1])
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from handeye_hal.arrays import FloatArray
from handeye_hal.errors import HandeyeError
from handeye_hal.signals import Signal

__all__ = ["RunLog", "UndeclaredSignalError"]


class UndeclaredSignalError(HandeyeError, LookupError):
    """A plug-in read a signal that is not in the log or that it did not declare it reads.

    Examples: a task's metrics read ``ctrl.phase`` without listing it in ``Task.reads``;
    a script asks ``load_log(run)["q_ref"]`` of a run whose task gave no joint reference.
    """


class RunLog(Mapping[str, FloatArray]):
    """Signals of a run, each an array of shape ``(N, *signal.shape)``.

    Parameters
    ----------
    signals : sequence of Signal
        Declarations, in column order.
    table : ndarray, shape (N, total columns)
    """

    def __init__(self, signals: Sequence[Signal], table: FloatArray) -> None:
        self._signals = {s.name: s for s in signals}
        width = sum(s.size for s in signals)
        table = np.asarray(table, dtype=float).reshape(-1, width) if width else np.zeros((0, 0))
        self._table = table
        self._slices: dict[str, slice] = {}
        start = 0
        for s in signals:
            self._slices[s.name] = slice(start, start + s.size)
            start += s.size
        self._allowed: frozenset[str] | None = None
        self._reader = ""

    @property
    def rows(self) -> int:
        """Number of recorded ticks N."""
        return int(self._table.shape[0])

    @property
    def signals(self) -> tuple[Signal, ...]:
        """The declarations of the signals this view shows."""
        return tuple(s for name, s in self._signals.items() if self._may_read(name))

    def signal(self, name: str) -> Signal:
        self._check(name)
        return self._signals[name]

    def __getitem__(self, name: str) -> FloatArray:
        self._check(name)
        signal = self._signals[name]
        values = self._table[:, self._slices[name]]
        if not signal.shape:
            return values[:, 0]
        return values.reshape((self.rows, *signal.shape))

    def __contains__(self, name: object) -> bool:
        if not isinstance(name, str):
            return False
        if self._allowed is not None and not self._may_read(name):
            raise UndeclaredSignalError(self._refusal(name))
        return name in self._signals

    def __iter__(self) -> Iterator[str]:
        return (name for name in self._signals if self._may_read(name))

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def is_level(self, name: str, level: str) -> NDArray[np.bool_]:
        """Where the enumerated signal ``name`` is at ``level`` (by the level's name)."""
        return self[name] == self.signal(name).level(level)

    def head(self, rows: int) -> RunLog:
        """The first ``rows`` ticks (e.g. to re-score a run up to a moment)."""
        view = RunLog(list(self._signals.values()), self._table[:rows])
        view._allowed, view._reader = self._allowed, self._reader
        return view

    def visible_to(self, reader: str, allowed: Iterable[str]) -> RunLog:
        """A view in which ``reader`` may read only the signals ``allowed`` (names, or
        prefixes ending in ``.``: ``"truth."``); anything else raises
        :class:`UndeclaredSignalError`."""
        view = RunLog(list(self._signals.values()), self._table)
        view._allowed, view._reader = frozenset(allowed), reader
        return view

    def _may_read(self, name: str) -> bool:
        if self._allowed is None:
            return True
        return name in self._allowed or any(
            a.endswith(".") and name.startswith(a) for a in self._allowed)

    def _check(self, name: str) -> None:
        if not self._may_read(name):
            raise UndeclaredSignalError(self._refusal(name))
        if name not in self._signals:
            known = ", ".join(self._signals) or "none"
            raise UndeclaredSignalError(f"the log has no signal {name!r} (it has: {known})")

    def _refusal(self, name: str) -> str:
        return (f"{self._reader} read the signal {name!r}, which it does not declare it "
                f"reads; add it to {self._reader}'s `reads` (or measure it yourself)")

    def as_columns(self) -> dict[str, FloatArray]:
        """Every column by its CSV name (``q.j1`` ...), each of shape (N,)."""
        out: dict[str, FloatArray] = {}
        for name, signal in self._signals.items():
            if self._may_read(name):
                for i, column in enumerate(signal.columns()):
                    out[column] = self._table[:, self._slices[name].start + i]
        return out
