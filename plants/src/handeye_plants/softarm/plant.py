"""The SoftArm plant: exudyn arm + servo-valves + slow rubber effects + encoders."""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Literal

import numpy as np

from handeye_hal.arrays import FloatArray, as_vector
from handeye_hal.errors import ConfigError, SimulationDivergedError
from handeye_hal.plant import Adjustable, DeviceSet, Plant
from handeye_hal.signals import Signal
from handeye_hal.units import Kilograms, Pascals, Radians, Seconds
from handeye_plants.rng_state import rng_from_words, rng_words
from handeye_plants.softarm.devices import SoftArmEncoders, SoftArmValves
from handeye_plants.softarm.model import END_STOP_MARGIN, INTEGRATORS, ArmModel
from handeye_plants.softarm.parameters import (
    ACTIVE_BY_COUNT,
    JOINTS,
    MuscleLaw,
    gripper_position,
)
from handeye_plants.softarm.rubber import RubberEffects, RubberState
from handeye_plants.softarm.valves import ValveSegment
from handeye_plants.valve_grid import quantise

__all__ = ["SoftArmPlant"]

MAX_PAYLOAD = 3.0
"""[kg] (section 6.1.1: the arm can lift 3 kg)."""
DIVERGENCE_MARGIN = math.radians(25.0)
"""A joint this far beyond its range [rad] means the simulation has diverged."""


class SoftArmPlant(Plant):
    """Bridgestone SoftArm FAS-501 hanging from its top joint, driven by rubbertuator pairs.

    Parameters
    ----------
    joints : int
        Number of active joints: 1 (the upper arm, j2), 3 (j1-j3) or 5; the others are
        locked at 0.
    active_joints : tuple of int
        Explicit 1-based joint numbers to activate instead (e.g. ``[1]`` for the shoulder
        rotation of figure 6.5); overrides ``joints`` when given.
    payload : float
        Mass in the gripper [kg], 0-3.
    supply_pressure : float
        Highest tube pressure [Pa]; the 11-bit set-points span [0, supply].
    initial_pressure : float
        Pressure of every tube at reset [Pa].
    valve_time_constant : float
        First-order time constant of the tube pressure [s].
    valve_rate_limit : float
        Largest rate of change of a tube pressure [Pa/s].
    valve_bits : int
        Set-point resolution [bit].
    hysteresis, creep : bool
        Switch the rubber effects (see :mod:`handeye_plants.softarm.rubber`).
    hysteresis_kappa : float
        ΔD/D of the hysteresis [1].
    creep_gain : float
        Creep strain per unit relative pressure [1].
    creep_time_constant : float
        [s]
    thermal_drift_rate : float
        Growth rate of the pair asymmetry δ [1/s]; about 1.8e-5 gives figure 6.6's 2° in
        12 minutes.
    encoder_resolution : float
        Encoder quantum [rad].
    encoder_noise : float
        Standard deviation of encoder noise [rad].
    damping_ratio : float
        Viscous joint damping, as a fraction of critical damping at the middle position.
    integration_step : float
        Integration step [s]; a ``step(dt)`` that is not a multiple of it ends with a shorter
        step.
    integrator : "RK67" or "RK44"
        Exudyn's explicit Runge-Kutta method: order 6 at the default 5 ms step and order 4 at
        1 ms are both within 5e-4 deg of a fine reference over 20 s (``softarm_peer.py``);
        the first runs 1.6-2.1x faster (``benchmarks/softarm_rtf.py``).
    force_law : "symbolic" or "python"
        The muscle law as an exudyn symbolic user function (fast) or a Python callback (the
        benchmark's baseline); both give the same results.
    """

    truth_waits_for_step = True  # set-points act on the next step

    def __init__(
        self,
        *,
        joints: int = 1,
        active_joints: tuple[int, ...] = (),
        payload: Kilograms = 0.0,
        supply_pressure: Pascals = 6.0e5,
        initial_pressure: Pascals = 2.2e5,
        valve_time_constant: Seconds = 0.04,
        valve_rate_limit: float = 3.0e6,
        valve_bits: int = 11,
        hysteresis: bool = True,
        hysteresis_kappa: float = 0.02,
        creep: bool = True,
        creep_gain: float = 0.17,
        creep_time_constant: Seconds = 70.0,
        thermal_drift_rate: float = 0.0,
        encoder_resolution: Radians = 2 * math.pi / 2**14,
        encoder_noise: Radians = math.radians(0.01),
        damping_ratio: float = 0.3,
        integration_step: Seconds = 5e-3,
        integrator: Literal["RK67", "RK44"] = "RK67",
        force_law: Literal["symbolic", "python"] = "symbolic",
    ) -> None:
        if active_joints:
            if len(set(active_joints)) != len(active_joints) or not all(
                    1 <= j <= 5 for j in active_joints):
                raise ConfigError(f"expected distinct joint numbers 1..5, got "
                                  f"{list(active_joints)}", path="active_joints")
            active = tuple(sorted(j - 1 for j in active_joints))
        elif joints in ACTIVE_BY_COUNT:
            active = ACTIVE_BY_COUNT[joints]
        else:
            raise ConfigError(f"must be 1, 3 or 5 (or give active_joints), got {joints}",
                              path="joints")
        _check(0.0 <= payload <= MAX_PAYLOAD, "payload", f"must be in [0, {MAX_PAYLOAD}] kg",
               payload)
        _check(supply_pressure > 0, "supply_pressure", "must be > 0 Pa", supply_pressure)
        _check(0 <= initial_pressure <= supply_pressure, "initial_pressure",
               "must be in [0, supply_pressure] Pa", initial_pressure)
        _check(valve_time_constant >= 1e-3, "valve_time_constant", "must be >= 0.001 s",
               valve_time_constant)
        _check(valve_rate_limit >= 1e4, "valve_rate_limit", "must be >= 1e4 Pa/s",
               valve_rate_limit)
        _check(1 <= valve_bits <= 16, "valve_bits", "must be in 1..16", valve_bits)
        _check(0 <= hysteresis_kappa < 0.2, "hysteresis_kappa", "must be in [0, 0.2)",
               hysteresis_kappa)
        _check(0 <= creep_gain < 0.5, "creep_gain", "must be in [0, 0.5)", creep_gain)
        _check(creep_time_constant > 0, "creep_time_constant", "must be > 0 s",
               creep_time_constant)
        _check(abs(thermal_drift_rate) < 1e-2, "thermal_drift_rate",
               "must be below 0.01 1/s in magnitude", thermal_drift_rate)
        _check(encoder_resolution >= 0, "encoder_resolution", "must be >= 0 rad",
               encoder_resolution)
        _check(encoder_noise >= 0, "encoder_noise", "must be >= 0 rad", encoder_noise)
        _check(0 < damping_ratio <= 5, "damping_ratio", "must be in (0, 5]", damping_ratio)
        _check(1e-5 <= integration_step <= 0.05, "integration_step", "must be in [1e-5, 0.05] s",
               integration_step)
        _check(integrator in INTEGRATORS, "integrator", f"must be one of {sorted(INTEGRATORS)}",
               repr(integrator))

        self.active = active
        self.joint_names = tuple(JOINTS[i].name for i in active)
        self.n_joints = len(active)
        self.half_range = np.array([JOINTS[i].half_range for i in active])
        self._divergence_limit = self.half_range + END_STOP_MARGIN + DIVERGENCE_MARGIN
        self.supply_pressure = supply_pressure
        self.valve_bits = valve_bits
        self.initial_pressure = initial_pressure
        self.valve_time_constant = valve_time_constant
        self.valve_rate_limit = valve_rate_limit
        self.integration_step = integration_step
        self.encoder_resolution = encoder_resolution
        self.encoder_noise = encoder_noise
        self._initial_payload = payload
        self._initial_thermal_rate = thermal_drift_rate
        self._model = ArmModel(active, MuscleLaw(), payload=payload, damping_ratio=damping_ratio,
                               total_pressure=2 * initial_pressure, step=integration_step,
                               force_law=force_law, integrator=integrator)
        self._rubber = RubberState(self.n_joints, RubberEffects(
            hysteresis=hysteresis, kappa=hysteresis_kappa, creep=creep, beta=creep_gain,
            tau_creep=creep_time_constant))
        self._devices = DeviceSet(robot=SoftArmEncoders(self), valves=SoftArmValves(self))
        self.reset(0)

    # -- the Plant interface ------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._model.time

    @property
    def devices(self) -> DeviceSet:
        return self._devices

    @property
    def stochastic(self) -> bool:
        return self.encoder_noise > 0

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        self._p = np.full(2 * self.n_joints, self.initial_pressure)
        self._p_set = quantise(self._p, self.supply_pressure, self.valve_bits)
        self._rubber.restore({
            "rubber.direction": np.zeros(self.n_joints),
            "rubber.creep": np.zeros(2 * self.n_joints),
            "rubber.thermal": np.zeros(self.n_joints),
            "rubber.thermal_rate": np.array([self._initial_thermal_rate]),
        })
        self._model.set_payload(self._initial_payload)
        self._model.reset()

    def step(self, dt: float) -> None:
        """Advance ``dt`` seconds with the current pressure set-points."""
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        t0 = self.time
        q0 = self._model.q
        segment = ValveSegment.plan(self._p, self._p_set, self.valve_time_constant,
                                    self.valve_rate_limit)
        self._model.set_inputs(t0, segment, self._rubber.diameters(self._model.nominal_diameter))
        self._model.advance(t0 + dt)
        q = self._model.q
        self._check_divergence(q, t0 + dt)
        p_end = segment.at(dt)
        self._rubber.update(q - q0, 0.5 * (self._p + p_end), self.supply_pressure, dt)
        self._p = p_end

    def get_state(self) -> dict[str, FloatArray]:
        state = self._model.get_state()
        state.update(self._rubber.as_arrays())
        state["valves.p"] = self._p.copy()
        state["valves.p_set"] = self._p_set.copy()
        state["encoder.rng"] = rng_words(self._rng)
        return state

    def set_state(self, state: Mapping[str, FloatArray]) -> None:
        self._p = np.array(state["valves.p"], dtype=float)
        self._p_set = np.array(state["valves.p_set"], dtype=float)
        self._rubber.restore(dict(state))
        self._rng = rng_from_words(state["encoder.rng"])
        self._model.set_state(dict(state))

    def signals(self) -> tuple[Signal, ...]:
        n, names = (self.n_joints,), self.joint_names
        return (Signal("q", "rad", "true joint angles", n, names),
                Signal("dq", "rad/s", "true joint velocities", n, names),
                Signal("p", "Pa", "tube pressures, agonist then antagonist per joint",
                       (2 * self.n_joints,), self.devices.valves.channel_names
                       if self.devices.valves else ()),
                Signal("gripper_position", "m", "the gripper's centre", (3,), ("x", "y", "z")))

    def truth(self) -> dict[str, FloatArray]:
        return {**self.joint_truth(), "gripper_position": self.gripper_position()}

    def joint_truth(self) -> dict[str, FloatArray]:
        """The joint part of :meth:`truth`: ``q`` [rad], ``dq`` [rad/s], ``p`` [Pa]."""
        return {"q": self._model.q, "dq": self._model.dq, "p": self._p.copy()}

    def gripper_position(self) -> FloatArray:
        """The gripper's centre in the base frame [m], shape (3,)."""
        q_full = np.zeros(len(JOINTS))
        q_full[list(self.active)] = self._model.q
        return gripper_position(q_full)

    # -- what the devices use -----------------------------------------------------------
    def measured_angles(self) -> FloatArray:
        """Encoder reading [rad]: true angle + noise, rounded to the encoder resolution."""
        q = self._model.q
        if self.encoder_noise:
            q = q + self.encoder_noise * self._rng.standard_normal(q.size)
        if self.encoder_resolution:
            q = np.round(q / self.encoder_resolution) * self.encoder_resolution
        return q

    def command_pressures(self, pressures: FloatArray) -> None:
        """Take validated set-points [Pa] (shape (2n,)), rounded to the valves' grid."""
        self._p_set = quantise(pressures, self.supply_pressure, self.valve_bits)

    @property
    def tube_pressures(self) -> FloatArray:
        """Current tube pressures [Pa], shape (2n,), agonist then antagonist per joint."""
        return self._p.copy()

    # -- changes during a run -----------------------------------------------------------
    adjustable = MappingProxyType({
        "payload": Adjustable("kg", "mass in the gripper", 0.0, MAX_PAYLOAD),
        "thermal_drift_rate": Adjustable("1/s", "growth rate of the pair asymmetry",
                                         -1e-2, 1e-2),
        "thermal_offset": Adjustable("1", "pair asymmetry of every joint", -0.2, 0.2),
    })

    def _adjust(self, name: str, value: float) -> None:
        if name == "payload":
            self.set_payload(value)
        elif name == "thermal_drift_rate":
            self.set_thermal_drift_rate(value)
        else:
            self.set_thermal_offset(value)

    @property
    def payload(self) -> float:
        return self._model.payload

    def set_payload(self, mass: float) -> None:
        """Put ``mass`` [kg] (0-3) in the gripper from now on."""
        _check(0.0 <= mass <= MAX_PAYLOAD, "payload", f"must be in [0, {MAX_PAYLOAD}] kg", mass)
        self._model.set_payload(float(mass))

    def set_thermal_drift_rate(self, rate: float) -> None:
        """Let the pair asymmetry grow at ``rate`` [1/s] from now on."""
        self._rubber.thermal_rate = float(rate)

    def set_thermal_offset(self, offset: float | FloatArray) -> None:
        """Set the pair asymmetry δ of every active joint [1] directly."""
        value = np.broadcast_to(np.asarray(offset, dtype=float), (self.n_joints,))
        self._rubber.thermal = as_vector(value, self.n_joints, "thermal offset")

    def _check_divergence(self, q: FloatArray, t: float) -> None:
        if np.all(np.abs(q) <= self._divergence_limit):  # False for NaN as well
            return
        bad = ~(np.abs(q) <= self._divergence_limit)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise SimulationDivergedError(
                f"SoftArm joint {self.joint_names[i]} reached {np.degrees(q[i]):.1f} deg at "
                f"t = {t:.3f} s (range ±{np.degrees(self.half_range[i]):.0f} deg); the "
                "simulation diverged - reduce integration_step or check the parameters")


def _check(ok: bool, key: str, expected: str, got: object) -> None:
    if not ok:
        raise ConfigError(f"{expected}, got {got}", path=key)
