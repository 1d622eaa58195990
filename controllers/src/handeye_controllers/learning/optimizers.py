"""Minimisers of thesis section 2.3, all on a function returning (error, gradient).

``bp``   error back-propagation: gradient steps with a learning rate and momentum
``sd``   steepest descent with line minimisation
``fr``   Fletcher-Reeves conjugate gradient
``cg``   Polak-Ribière conjugate gradient with Powell's restarts (eqs. 2.44-2.50): the
         thesis's choice and the default of the learning controllers
``bfgs`` quasi-Newton: scipy's BFGS (the thesis used DFP, of the same family; BFGS is the
         better-conditioned update that scipy maintains)

Line minimisation uses scipy's strong-Wolfe line search; the rest is written here because
no library offers Fletcher-Reeves or Powell's restart procedure. An *evaluation* is one
computation of error and gradient at a new point, as the thesis counts them.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from handeye_hal.arrays import FloatArray

__all__ = ["METHODS", "MinimizeResult", "minimize"]

ErrorAndGradient = Callable[[FloatArray], tuple[float, FloatArray]]
METHODS = ("bp", "sd", "fr", "cg", "bfgs")


@dataclass(frozen=True)
class MinimizeResult:
    """Outcome of :func:`minimize`.

    Attributes
    ----------
    weights : ndarray, shape (n,)
        The best point found.
    error : float
    evaluations : int
        Error-and-gradient evaluations used.
    reached_target : bool
        Whether ``error <= target``.
    """

    weights: FloatArray
    error: float
    evaluations: int
    reached_target: bool


class _Stop(Exception):
    """Raised inside the minimisers when the target or the budget is reached."""


class _Counted:
    """Counts evaluations, remembers the best point and stops at the target or budget."""

    def __init__(self, fun: ErrorAndGradient, target: float, budget: int) -> None:
        self.fun = fun
        self.target = target
        self.budget = budget
        self.evaluations = 0
        self.best_error = np.inf
        self.best_w: FloatArray | None = None
        self._x: FloatArray | None = None
        self._value: tuple[float, FloatArray] = (np.inf, np.zeros(0))

    def __call__(self, w: FloatArray) -> tuple[float, FloatArray]:
        if self._x is not None and np.array_equal(w, self._x):
            return self._value
        if self.evaluations >= self.budget:
            raise _Stop
        error, gradient = self.fun(w)
        self.evaluations += 1
        self._x, self._value = w.copy(), (error, gradient)
        if error < self.best_error:
            self.best_error, self.best_w = error, w.copy()
        if error <= self.target:
            raise _Stop
        return error, gradient

    def f(self, w: FloatArray) -> float:
        return self(w)[0]

    def g(self, w: FloatArray) -> FloatArray:
        return self(w)[1]


def minimize(fun: ErrorAndGradient, w0: FloatArray, method: str = "cg", *,
             target: float = 0.0, max_evaluations: int = 1000, learning_rate: float = 0.1,
             momentum: float = 0.9) -> MinimizeResult:
    """Minimise ``fun`` from ``w0`` until ``error <= target`` or the budget is spent.

    Parameters
    ----------
    fun : callable
        ``w -> (error, gradient)`` with ``gradient`` of the shape of ``w``.
    w0 : ndarray, shape (n,)
    method : {"bp", "sd", "fr", "cg", "bfgs"}
    target : float
        Stop as soon as an evaluation reaches this error.
    max_evaluations : int
    learning_rate, momentum : float
        For ``bp`` only.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    counted = _Counted(fun, target, max_evaluations)
    w = np.array(w0, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):  # divergence shows as a failed run
        try:
            if method == "bp":
                _backprop(counted, w, learning_rate, momentum)
            elif method == "bfgs":
                _bfgs(counted, w)
            else:
                _line_search_method(counted, w, method)
        except _Stop:
            pass
    best = counted.best_w if counted.best_w is not None else w
    return MinimizeResult(weights=best, error=float(counted.best_error),
                          evaluations=counted.evaluations,
                          reached_target=bool(counted.best_error <= target))


def _backprop(counted: _Counted, w: FloatArray, rate: float, momentum: float) -> None:
    step = np.zeros_like(w)
    while True:
        _, g = counted(w)
        step = momentum * step - rate * g
        w = w + step
        if not np.all(np.isfinite(w)):
            return


def _bfgs(counted: _Counted, w: FloatArray) -> None:
    def stop_when_done(intermediate_result: object) -> None:
        if counted.evaluations >= counted.budget:
            raise StopIteration

    scipy.optimize.minimize(counted, w, jac=True, method="BFGS", callback=stop_when_done,
                            options={"maxiter": counted.budget, "gtol": 1e-12})


def _line_minimum(counted: _Counted, w: FloatArray, d: FloatArray, error: float,
                  g: FloatArray, previous_error: float | None) -> float | None:
    """Step length along ``d`` from a strong-Wolfe line search (None when it fails).

    The first trial step comes from the last decrease of the error, as in scipy's own CG;
    when the search fails (typically a first step so long that the sigmoids saturate),
    it is retried along shorter multiples of ``d``.
    """
    with warnings.catch_warnings():  # a failed search is handled here and by the caller
        warnings.filterwarnings("ignore", message="(The line search algorithm|Rounding errors)")
        for shrink in (1.0, 1e-1, 1e-2, 1e-3):
            old = previous_error if shrink == 1.0 else None
            alpha = scipy.optimize.line_search(counted.f, counted.g, w, shrink * d, gfk=g,
                                               old_fval=error, old_old_fval=old, c2=0.1,
                                               maxiter=30)[0]
            if alpha is not None:
                return float(alpha) * shrink
    return None


def _line_search_method(counted: _Counted, w: FloatArray, method: str) -> None:
    n = w.size
    error, g = counted(w)
    previous_error: float | None = None
    d = -g
    restart_d = d  # Powell: the direction of the last restart, d_k
    restart_dg: FloatArray | None = None  # g_{k+1} − g_k
    since_restart = 0
    while True:
        if not np.any(g):
            return  # a stationary point
        alpha = _line_minimum(counted, w, d, error, g, previous_error)
        if alpha is None:
            if since_restart == 0:
                return  # even steepest descent cannot make progress
            d, since_restart, restart_dg = -g, 0, None
            continue
        w_next = w + alpha * d
        error_next, g_next = counted(w_next)
        dg = g_next - g
        if method == "sd":
            d_next = -g_next
        elif method == "fr":
            d_next = -g_next + (g_next @ g_next) / (g @ g) * d
            if since_restart + 1 >= n or d_next @ g_next >= 0:
                d_next, since_restart = -g_next, -1
        else:  # Polak-Ribière with Powell's restarts (2.47-2.50)
            if since_restart == 0:
                restart_d, restart_dg = d, dg
            beta = (g_next @ dg) / (d @ dg)  # (2.48)
            d_next = -g_next + beta * d
            if since_restart > 0 and restart_dg is not None:
                d_next = d_next + (g_next @ restart_dg) / (restart_d @ restart_dg) * restart_d
            g2 = g_next @ g_next
            orthogonal = abs(g @ g_next) < 0.2 * g2  # (2.49)
            downhill = -1.2 * g2 <= d_next @ g_next <= -0.8 * g2  # (2.50)
            if not (orthogonal and downhill) or since_restart + 1 >= n:
                # restart: the last direction becomes the new restart direction
                beta = (g_next @ dg) / (d @ dg)
                d_next = -g_next + beta * d
                if d_next @ g_next >= 0:
                    d_next = -g_next
                since_restart = -1
        previous_error = error
        w, error, g, d = w_next, error_next, g_next, d_next
        since_restart += 1
