"""The kalman-tracking controller's parameters, one group per part (seed 002).

Each group is a table of the scenario's ``[controller]``; a group that switches a phase on
(``loading``, ``reaction_time_learning``, ``lambda_search``) is absent by default::

    [controller]
    name = "kalman-tracking"
    [controller.pursuit]
    reaction_time_ms = 230
    [controller.loading]          # drop objects into the waggon
    match_tolerance_mm = 10

A bad value is reported under its own key, e.g. ``controller.loading.match_frames``.
"""

from __future__ import annotations

from dataclasses import dataclass

from handeye_hal.errors import ConfigError
from handeye_hal.units import Meters, MetersPerSecond, MetersPerSecond2, Seconds

__all__ = ["Calibration", "Filters", "LambdaSearch", "Loading", "Pursuit",
           "ReactionTimeLearning"]


def _positive(**values: float) -> None:
    for key, value in values.items():
        if not value > 0:
            raise ConfigError(f"must be > 0, got {value}", path=key)


def _at_least_one(**values: int) -> None:
    for key, value in values.items():
        if value < 1:
            raise ConfigError(f"must be >= 1, got {value}", path=key)


@dataclass(frozen=True, kw_only=True)
class Calibration:
    """Hand-eye calibration (section 2.2): the lamp visits a grid of nodes.

    Attributes
    ----------
    grid : (int, int)
        Nodes (columns, rows); 16 × 8 in the paper.
    margin : float
        Distance of the outer nodes from the workspace border [m].
    validation_points : int
        Random points visited afterwards, to judge the table.
    """

    grid: tuple[int, int] = (16, 8)
    margin: Meters = 0.1
    validation_points: int = 20

    def __post_init__(self) -> None:
        if min(self.grid) < 2:
            raise ConfigError(f"expected at least 2 × 2 nodes, got {list(self.grid)}",
                              path="grid")
        if self.margin < 0:
            raise ConfigError(f"must be >= 0 m, got {self.margin}", path="margin")
        if self.validation_points < 0:
            raise ConfigError(f"must be >= 0, got {self.validation_points}",
                              path="validation_points")


@dataclass(frozen=True, kw_only=True)
class Filters:
    """The Singer filter (section 3.1) and its two baselines.

    Attributes
    ----------
    sigma_m : float
        Acceleration spread of the Singer model [m/s²].
    beta : float
        Manoeuvring rate [1/s].
    measurement_noise : float
        σw of a mapped position [m].
    cv_sigma_a : float or None
        White-noise acceleration of the constant-velocity baseline [m/s²]; None: σm.
    """

    sigma_m: MetersPerSecond2 = 0.7
    beta: float = 1.0
    measurement_noise: Meters = 0.003
    cv_sigma_a: MetersPerSecond2 | None = None

    def __post_init__(self) -> None:
        _positive(sigma_m=self.sigma_m, beta=self.beta,
                  measurement_noise=self.measurement_noise)
        if self.cv_sigma_a is not None:
            _positive(cv_sigma_a=self.cv_sigma_a)


@dataclass(frozen=True, kw_only=True)
class Pursuit:
    """The hand's pursuit of the prediction (eq. 5).

    Attributes
    ----------
    reaction_time : float
        RT: how far ahead of the last frame the target is predicted [s].
    velocity_scale : float
        λ of the planner.
    v_ref, a_ref : float
        The planner's bounds at λ = 1 [m/s, m/s²].
    gain_ref : float
        The planner's approach rate near the target at λ = 1 [1/s].
    """

    reaction_time: Seconds = 0.2
    velocity_scale: float = 1.0
    v_ref: MetersPerSecond = 0.8
    a_ref: MetersPerSecond2 = 2.0
    gain_ref: float = 6.0

    def __post_init__(self) -> None:
        if self.reaction_time < 0:
            raise ConfigError(f"must be >= 0 s, got {self.reaction_time}",
                              path="reaction_time")
        _positive(velocity_scale=self.velocity_scale, v_ref=self.v_ref, a_ref=self.a_ref,
                  gain_ref=self.gain_ref)


@dataclass(frozen=True, kw_only=True)
class Loading:
    """Dropping objects into the waggon (section 4); needs a gripper.

    Attributes
    ----------
    match_tolerance : float
        Largest hand–waggon distance that counts as matched [m].
    match_frames : int
        Consecutive matched images before a release.
    max_acceleration : float
        Largest filtered waggon acceleration at a release [m/s²].
    reload_time : float
        Time from a release to switching the magnet on again [s].
    fall_time : float
        Time a released object takes to land in the waggon [s].
    """

    match_tolerance: Meters = 0.01
    match_frames: int = 4
    max_acceleration: MetersPerSecond2 = 0.3
    reload_time: Seconds = 1.0
    fall_time: Seconds = 0.1

    def __post_init__(self) -> None:
        _positive(match_tolerance=self.match_tolerance, max_acceleration=self.max_acceleration)
        _at_least_one(match_frames=self.match_frames)
        if self.reload_time < 0 or self.fall_time < 0:
            raise ConfigError(f"must be >= 0 s, got {self.reload_time}, {self.fall_time}",
                              path="reload_time")


@dataclass(frozen=True, kw_only=True)
class ReactionTimeLearning:
    """Learning RT by stochastic optimisation while tracking (section 3.2).

    Attributes
    ----------
    rounds, images, repeats : int
        Comparisons, images per trial and trials per RT of the search.
    perturbation : float
        Standard deviation of the first perturbation [s] ...
    shrink : float
        ... and its factor after each round, in (0, 1].
    detector : (float, float) or None
        Where a light detector sees the train pass [m]: each trial is then the ``images``
        images after a pass. None: trials are consecutive images anywhere on the loop.
    detector_radius : float
        The target passes the detector when its mapped position comes this close [m].
    """

    rounds: int = 20
    images: int = 30
    repeats: int = 4
    perturbation: Seconds = 0.05
    shrink: float = 1.0
    detector: tuple[Meters, Meters] | None = None
    detector_radius: Meters = 0.05

    def __post_init__(self) -> None:
        _at_least_one(rounds=self.rounds, images=self.images, repeats=self.repeats)
        _positive(perturbation=self.perturbation, detector_radius=self.detector_radius)
        if not 0 < self.shrink <= 1:
            raise ConfigError(f"must be in (0, 1], got {self.shrink}", path="shrink")


@dataclass(frozen=True, kw_only=True)
class LambdaSearch:
    """Choosing λ by reaching trials from random places (section 3.3, eq. 7).

    Attributes
    ----------
    scales : tuple of float
        Candidate λ.
    trials : int
        Reaching trials per candidate.
    alpha : float
        Weight of the mean grasping time in J = α·T̄grasp + λ [1/s].
    grasp_tolerance : float
        Hand–target distance that counts as grasped [m] ...
    grasp_frames : int
        ... in this many consecutive images.
    timeout : float
        Longest reaching trial [s].
    """

    scales: tuple[float, ...] = (1.0, 1.3, 1.6)
    trials: int = 10
    alpha: float = 1.0
    grasp_tolerance: Meters = 0.01
    grasp_frames: int = 4
    timeout: Seconds = 10.0

    def __post_init__(self) -> None:
        if not self.scales or min(self.scales) <= 0:
            raise ConfigError(f"expected one or more λ > 0, got {list(self.scales)}",
                              path="scales")
        _at_least_one(trials=self.trials, grasp_frames=self.grasp_frames)
        _positive(alpha=self.alpha, grasp_tolerance=self.grasp_tolerance, timeout=self.timeout)
