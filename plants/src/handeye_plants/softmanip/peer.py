"""The same body as a Cosserat rod in PyElastica: the cross-check of the exudyn chain.

PyElastica (the field's Cosserat-rod simulator) is a test and benchmark extra of
``handeye-plants[test]``, never a runtime dependency: this module imports it and is
imported only by tests/plants and benchmarks/softmanip_rtf.py.

The rod has the body's length, radius, bending stiffness (a solid section with the
modulus that gives EI) and distributed mass; shear modulus E/3 (incompressible). The
chambers act as its rest curvature (the same κ = M/EI) and rest stretch, the camera and
payload as a force at the tip (their weight: at rest only the force matters), gravity as
a body force. It is clamped at the base and damped until it rests.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import elastica as ea
import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_plants.softmanip.body import SoftBody

__all__ = ["Rod", "RodResult", "rod_at_rest"]


class _Simulator(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
    pass


class Rod:
    """The body as a PyElastica rod of ``elements`` elements, stepped at ``dt`` [s] with
    position Verlet; ``damping`` [1/s] is about half the first mode's critical damping."""

    def __init__(self, body: SoftBody, *, payload: float = 0.0,
                 gravity: tuple[float, float, float] | FloatArray = (0.0, 0.0, 9.81),
                 elements: int = 30, dt: float = 1e-5, damping: float = 40.0) -> None:
        self.body, self.dt = body, dt
        radius, length = body.diameter / 2, body.length
        youngs = body.bending_stiffness / (math.pi * radius**4 / 4)
        density = (body.mass - body.tip_mass) / (math.pi * radius**2 * length)
        self.rod = ea.CosseratRod.straight_rod(
            elements, np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]),
            length, radius, density, youngs_modulus=youngs, shear_modulus=youngs / 3)
        self._simulator = _Simulator()
        self._simulator.append(self.rod)
        self._simulator.constrain(self.rod).using(ea.OneEndFixedBC,
                                                  constrained_position_idx=(0,),
                                                  constrained_director_idx=(0,))
        g = np.asarray(gravity, dtype=float)
        self._simulator.add_forcing_to(self.rod).using(ea.GravityForces, acc_gravity=g)
        self._simulator.add_forcing_to(self.rod).using(
            ea.EndpointForces, np.zeros(3), (body.tip_mass + payload) * g, ramp_up_time=0.05)
        self._simulator.dampen(self.rod).using(ea.AnalyticalLinearDamper,
                                               uniform_damping_constant=damping, time_step=dt)
        self._simulator.finalize()
        self._stepper = ea.PositionVerlet()
        self.time = np.float64(0.0)

    def set_pressures(self, pressures: FloatArray) -> None:
        """The chambers' rest curvature and stretch for pressures (3,) [Pa]."""
        pressures = np.asarray(pressures, dtype=float)
        kappa = self.body.curvature(pressures)
        self.rod.rest_kappa[0, :], self.rod.rest_kappa[1, :] = kappa
        self.rod.rest_sigma[2, :] = self.body.elongation(pressures)

    def advance(self, duration: float) -> None:
        for _ in range(round(duration / self.dt)):
            self.time = self._stepper.step(self._simulator, self.time, np.float64(self.dt))

    @property
    def tip(self) -> FloatArray:
        return self.rod.position_collection[:, -1].copy()


@dataclass(frozen=True)
class RodResult:
    """The rod's tip at the end [m], the simulated time [s] and the wall time it took [s]."""

    tip: FloatArray
    simulated: float
    wall: float


def rod_at_rest(body: SoftBody, pressures: FloatArray, *, duration: float = 1.5,
                **options: Any) -> RodResult:
    """Simulate the rod for ``duration`` [s] at constant pressures (at rest by then) and
    return its tip; ``options`` go to :class:`Rod`."""
    rod = Rod(body, **options)
    rod.set_pressures(pressures)
    start = time.perf_counter()
    rod.advance(duration)
    return RodResult(tip=rod.tip, simulated=duration, wall=time.perf_counter() - start)
