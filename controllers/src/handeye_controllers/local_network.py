"""The local-network pressure controller of thesis section 6.3.

Per joint, a network ``(p1, θ, θ', θ'', θd, θd', θd'') → p1`` (15 hidden units in the
thesis, 25 here) learns the inverse dynamics of the joint from what the arm actually did:
after each tick the sample ``(p1[i], θ[i], θ'[i], θ''[i], θ[i+1], θ'[i+1], θ''[i+1]) →
p1[i+1]`` says which pressure took the joint from state i to state i+1. To act, the
network is asked for the pressure that takes the current state to the *wanted* next
state. The total pressure p1 + p2 is held constant, so p2 follows from p1. Derivatives
come from the orthonormal-polynomial fit of appendix B.5. Learning starts at the first
tick; nothing is trained offline.

The choices that make this work on the simulated arm, each measured in docs/controllers.md:
learning samples from derivative fits *centred* on ticks i and i+1 (``sample_half_window``
ticks late); weight decay against near-collinear inputs; a wanted next state that heads
back to the trajectory with ``tracking_rate``; the *measured* pressure as the sample's
output (``target``), turned into a set-point through the valve's learned lag
(:class:`~.learning.valve_lag.ValveLag`); and ``change_detection``, which drops the samples
of a plant that changed (:class:`~.learning.change.ChangeDetector`).

Inputs and output are scaled to about [−1, 1]: pressures by the total pressure, angles by
the joint range, velocities and accelerations by ``velocity_scale`` and
``acceleration_scale``. Samples go to a hypercube of bins over that space (one per
granularity given; several learners of different granularity feed the controller, which
uses the one that fits the newest samples best).
"""

from __future__ import annotations

import logging
from pathlib import Path
from types import MappingProxyType
from typing import Literal

import numpy as np

from handeye_controllers.learning.bank import BANK_LAYOUT, LearnerBank
from handeye_controllers.learning.derivatives import fit_derivatives
from handeye_controllers.learning.memory import HypercubeBins
from handeye_controllers.learning.network import Network
from handeye_controllers.learning.storage import load_arrays, save_arrays
from handeye_controllers.local_network_joint import (
    N_INPUTS,
    HistoryRow,
    JointLearning,
    joint_arrays,
    restore_joints,
)
from handeye_controllers.pressure_pairs import PressurePairs
from handeye_hal.arrays import FloatArray
from handeye_hal.controller import Controller, LearnedState
from handeye_hal.errors import ConfigError, unobserved
from handeye_hal.signals import Signal
from handeye_hal.types import Command, Observation, Reference, RigDescription
from handeye_hal.units import Pascals, RadiansPerSecond, RadiansPerSecond2, Seconds

__all__ = ["LocalNetworkController"]

log = logging.getLogger(__name__)

class LocalNetworkController(Controller, LearnedState):
    """Learning pressure controller, one network per joint (thesis 6.3).

    Parameters
    ----------
    hidden : int
        Hidden units per network (15 in the thesis).
    total_pressure : float
        p1 + p2 held for every joint [Pa].
    method : str
        Minimiser of the learning core (``"cg"``: Polak-Ribière with Powell restarts).
    learning : "inline", "thread", "process" or "frozen"
        ``inline`` trains a bounded round in every tick (deterministic; for simulated
        runs); ``thread`` trains in threads beside the loop; ``process`` in processes of
        their own (for real-time runs: the tick shares neither time nor the interpreter
        lock with learning); ``frozen`` never trains (a learned state, unchanged).
    evaluations_per_round : int
        Error-and-gradient evaluations per training round.
    granularity : tuple of int
        Bins per input dimension of each learner's hypercube.
    replace : "newer" or "better"
        What replaces a sample in an occupied bin (``newer`` keeps adapting).
    memory_span : tuple of int
        Per learner (one entry per ``granularity`` entry, or empty for none): forget
        samples after this many newer ones (0: never); see
        :class:`~handeye_controllers.learning.memory.HypercubeBins`. A coarse learner
        that forgets beside a fine one that remembers follows changes of the plant fast
        without losing accuracy (thesis 4.2.4).
    velocity_scale : float
        Joint speed that maps to 1 [rad/s].
    acceleration_scale : float
        Joint acceleration that maps to 1 [rad/s²].
    derivative_window : int
        Samples in the end-point polynomial fit of θ used to act.
    sample_half_window : int
        Half width h of the centred fits used for learning samples; samples arrive h
        ticks late.
    weight_decay : float
        Penalty on the squared weights per sample.
    exploration : float
        Standard deviation of random changes to p1 while learning, as a fraction of the
        total pressure; decays over ``exploration_time``.
    exploration_time : float
        [s]
    tracking_rate : float
        How fast the wanted next state returns to the trajectory when the joint is off it
        [1/s] (critically damped: θ''w = θ''d + 2λ(θ'd − θ') + λ²(θd − θ)).
    target : "pressure" or "command"
        What a sample's output is: the pressure measured at i+1 (then inverted through the
        learned valve lag) or, as in the thesis, the set-point sent at i.
    change_detection : bool
        Drop every stored sample when the prediction error of new ones jumps (after
        ``exploration_time``); the weights stay and relearn from the new samples.
    """

    requires = frozenset({"robot", "valves"})
    needs_reference = MappingProxyType({"q": None, "dq": None, "ddq": None})

    def __init__(
        self,
        rig: RigDescription,
        *,
        hidden: int = 25,
        total_pressure: Pascals = 4.4e5,
        method: Literal["bp", "sd", "fr", "cg", "bfgs"] = "cg",
        learning: Literal["inline", "thread", "process", "frozen"] = "inline",
        evaluations_per_round: int = 40,
        granularity: tuple[int, ...] = (6,),
        replace: Literal["newer", "better"] = "newer",
        memory_span: tuple[int, ...] = (),
        velocity_scale: RadiansPerSecond = 1.0,
        acceleration_scale: RadiansPerSecond2 = 5.0,
        derivative_window: int = 9,
        sample_half_window: int = 3,
        weight_decay: float = 3e-5,
        exploration: float = 0.1,
        exploration_time: Seconds = 60.0,
        tracking_rate: float = 8.0,
        target: Literal["pressure", "command"] = "pressure",
        change_detection: bool = True,
    ) -> None:
        super().__init__(rig)
        self.pairs = PressurePairs.for_rig(rig, total_pressure)
        if hidden < 1:
            raise ConfigError(f"must be >= 1, got {hidden}", path="hidden")
        if not granularity or min(granularity) < 1:
            raise ConfigError(f"expected one or more bin counts >= 1, got {granularity}",
                              path="granularity")
        for key, value in (("velocity_scale", velocity_scale), ("tracking_rate", tracking_rate),
                           ("acceleration_scale", acceleration_scale),
                           ("evaluations_per_round", evaluations_per_round)):
            if not value > 0:
                raise ConfigError(f"must be > 0, got {value}", path=key)
        if derivative_window < 3 or sample_half_window < 1:
            raise ConfigError("derivative_window must be >= 3 and sample_half_window >= 1")
        if weight_decay < 0:
            raise ConfigError(f"must be >= 0, got {weight_decay}", path="weight_decay")
        if exploration < 0 or exploration_time < 0:
            raise ConfigError("must be >= 0", path="exploration")
        self.network = Network(N_INPUTS, hidden, 1)
        self.hidden = hidden
        self.total = total_pressure
        self.method = method
        self.learning = learning
        self.evaluations_per_round = evaluations_per_round
        self.granularity = tuple(granularity)
        self.replace = replace
        if memory_span and (len(memory_span) != len(granularity) or min(memory_span) < 0):
            raise ConfigError(f"expected one span >= 0 per granularity entry "
                              f"({len(granularity)}), got {list(memory_span)}",
                              path="memory_span")
        self.memory_span = tuple(memory_span) or (0,) * len(granularity)
        self.velocity_scale = velocity_scale
        self.acceleration_scale = acceleration_scale
        self.derivative_window = derivative_window
        self.sample_half_window = sample_half_window
        self.weight_decay = weight_decay
        self.exploration = exploration
        self.exploration_time = exploration_time
        self.tracking_rate = tracking_rate
        if target not in ("pressure", "command"):
            raise ConfigError(f"expected 'pressure' or 'command', got {target!r}", path="target")
        self.target = target
        self.change_detection = change_detection
        if rig.joint_limits is None:
            raise ConfigError("the rig describes no joint limits")
        self._range = np.maximum(np.abs(rig.joint_limits.lower), np.abs(rig.joint_limits.upper))
        self._joints: list[JointLearning] = []

    # -- scaling ------------------------------------------------------------------------
    def _state(self, j: int, p1: float, theta: float, rate: float, acc: float) -> FloatArray:
        return np.array([2 * p1 / self.total - 1, theta / self._range[j],
                         rate / self.velocity_scale, acc / self.acceleration_scale])

    def _pressure(self, scaled: float) -> float:
        return float(np.clip(0.5 * (scaled + 1) * self.total, self.pairs.low, self.pairs.high))

    # -- the Controller interface ---------------------------------------------------------
    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode; learned weights and samples are kept (the first reset draws
        the initial weights from ``rng``)."""
        self._rng = rng
        self._t0: float | None = None
        if not self._joints:
            self._joints = [self._new_joint(rng) for _ in range(self.rig.n_joints)]
        for joint in self._joints:
            joint.derivatives.reset()
            joint.history.clear()
            joint.previous_centre = None
        self._diagnostics = {"samples": 0.0, "train_error": float("nan"),
                             "rate_estimate": 0.0, "learner": 0.0, "valve_lag": float("nan"),
                             "changes": 0.0}

    def _new_joint(self, rng: np.random.Generator) -> JointLearning:
        memories = [HypercubeBins(low=[-1.0] * N_INPUTS, high=[1.0] * N_INPUTS,
                                  granularity=cells, n_outputs=1, replace=self.replace,
                                  max_age=span)
                    for cells, span in zip(self.granularity, self.memory_span, strict=True)]
        bank = LearnerBank(self.network, memories, self.network.initial_weights(rng, scale=0.5),
                           learning=self.learning, method=self.method,
                           evaluations_per_round=self.evaluations_per_round,
                           weight_decay=self.weight_decay)
        return JointLearning(bank, self.derivative_window, self.sample_half_window)

    def step(self, observation: Observation, reference: Reference) -> Command:
        if observation.joints is None:
            raise unobserved("joint state", "robot")
        if observation.pressures is None:
            raise unobserved("pressures", "valves")
        t = observation.t
        dt = self.rig.control_period
        self._t0 = t if self._t0 is None else self._t0
        q_ref = observation.joints.q if reference.q is None else reference.q
        dq_ref = np.zeros_like(q_ref) if reference.dq is None else reference.dq
        ddq_ref = np.zeros_like(q_ref) if reference.ddq is None else reference.ddq
        p = np.empty(2 * self.rig.n_joints)
        kp, kv = self.tracking_rate**2, 2 * self.tracking_rate
        for j, joint in enumerate(self._joints):
            theta_measured = float(observation.joints.q[j])
            p1_measured = float(observation.pressures.p[2 * j])
            joint.history.append(HistoryRow(t, theta_measured, 2 * p1_measured / self.total - 1))
            if len(joint.history) >= 2:  # what the last set-point did to the pressure
                before, now = joint.history[-2], joint.history[-1]
                joint.valve.update(before.pressure, before.command, now.pressure)
            self._learn(j, joint, t)
            estimate = joint.derivatives.update(t, theta_measured)
            theta, rate = estimate.value, estimate.rate
            state = self._state(j, p1_measured, theta, rate, estimate.acceleration)
            # The state to reach one period ahead: on the trajectory it is the trajectory's
            # next state; off it, a state the joint can reach, heading back to it.
            acc = float(ddq_ref[j] + kv * (dq_ref[j] - rate) + kp * (q_ref[j] - theta))
            wanted = self._state(j, 0.0, theta + rate * dt + 0.5 * acc * dt * dt,
                                 rate + acc * dt, acc)[1:]
            learner = joint.bank.select()
            joint.bank.train()  # an inline learner trains here, in the tick
            scaled = float(self.network.forward(joint.bank.weights(),
                                                np.concatenate([state, wanted])[None, :])[0, 0])
            if self.target == "pressure":  # the network gave the pressure to reach
                scaled = joint.valve.setpoint(float(state[0]), scaled)
            scaled += self._exploration_noise(t)
            p1 = self._pressure(scaled)
            joint.history[-1].command = 2 * p1 / self.total - 1  # the set-point sent now
            p[2 * j:2 * j + 2] = self.pairs.split(np.array([p1]))
            if j == 0:
                self._diagnostics = {
                    "samples": float(len(learner.memory)),
                    "train_error": float(learner.last_error),
                    "rate_estimate": rate,
                    "learner": float(joint.bank.driver),
                    "valve_lag": joint.valve.alpha,
                    "changes": float(joint.change.changes),
                }
        return Command(pressures=p)

    def _learn(self, j: int, joint: JointLearning, t: float) -> None:
        """Add the sample that the centred fit of the middle of the history completes."""
        history = joint.history
        if len(history) < history.maxlen:  # type: ignore[operator]
            return
        h = self.sample_half_window
        times = np.array([row.t for row in history])
        angles = np.array([row.theta for row in history])
        fit = fit_derivatives(times, angles, at=float(times[h]), degree=2)
        centre = np.array([history[h].pressure, fit.value / self._range[j],
                           fit.rate / self.velocity_scale,
                           fit.acceleration / self.acceleration_scale])
        if joint.previous_centre is not None:
            x = np.concatenate([joint.previous_centre, centre[1:]])
            # the pressure reached at the centre (or the set-point that led there)
            y = np.array([history[h].pressure if self.target == "pressure"
                          else history[h - 1].command])
            # exploration's scatter is no change; frozen weights could not relearn
            if self.change_detection and self.learning != "frozen" \
                    and not self._exploring(t) and joint.forget_if_changed(self.network, x, y):
                log.info("joint %s: the plant changed at t = %.2f s (prediction error above "
                         "%g× its running level); the samples of before are dropped",
                         self.rig.joint_names[j], t, joint.change.ratio)
            joint.bank.add(x, y)
        joint.previous_centre = centre

    def _exploring(self, t: float) -> bool:
        return bool(self.exploration) and self._t0 is not None \
            and t - self._t0 < self.exploration_time

    def _exploration_noise(self, t: float) -> float:
        if not self.exploration or self._t0 is None:
            return 0.0
        fade = max(0.0, 1.0 - (t - self._t0) / self.exploration_time) \
            if self.exploration_time > 0 else 0.0
        return float(2 * self.exploration * fade * self._rng.standard_normal()) if fade else 0.0

    def signals(self) -> tuple[Signal, ...]:
        return (Signal("samples", "1", "samples in the driving learner's bins (joint 1)"),
                Signal("train_error", "1", "mean squared training error of that learner "
                       "(scaled output)"),
                Signal("rate_estimate", "rad/s", "estimated velocity of joint 1"),
                Signal("learner", "1", "index of the learner driving joint 1"),
                Signal("valve_lag", "1", "learned α of p[i+1] − u = α·(p[i] − u), joint 1's "
                       "agonist valve"),
                Signal("changes", "1", "plant changes detected on joint 1 so far"))

    def diagnostics(self) -> dict[str, float]:
        return dict(self._diagnostics)

    def close(self) -> None:
        for joint in self._joints:
            joint.bank.close()

    # -- learned state ----------------------------------------------------------------------
    def save_learned(self, directory: Path) -> None:
        save_arrays(Path(directory), {
            "controller": "local-network", "layout": BANK_LAYOUT,
            "joints": list(self.rig.joint_names), "hidden": self.hidden,
            "granularity": list(self.granularity),
            "total_pressure": self.total, "velocity_scale": self.velocity_scale,
            "acceleration_scale": self.acceleration_scale, "target": self.target},
            joint_arrays(self._joints))

    def load_learned(self, directory: Path) -> None:
        description, arrays = load_arrays(Path(directory))
        mine = {"controller": "local-network", "joints": list(self.rig.joint_names),
                "hidden": self.hidden, "granularity": list(self.granularity),
                "target": self.target}
        for key, value in mine.items():
            # states saved before the pressure target existed learned set-points
            saved = description.get(key, "command" if key == "target" else None)
            if saved != value:
                hint = (f"; load it with `controller.target = \"{saved}\"`"
                        if key == "target" else "")
                raise ConfigError(f"learned state in {directory} has {key} = {saved!r}, "
                                  f"this controller {value!r}{hint}")
        restore_joints(self._joints, arrays, f"learned state in {str(directory)!r}")
