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

import elastica as ea
import numpy as np

from handeye_hal.arrays import FloatArray
from handeye_plants.softmanip.body import SoftBody

__all__ = ["RodResult", "rod_at_rest"]


class _Simulator(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
    pass


@dataclass(frozen=True)
class RodResult:
    """The rod's tip at the end [m], the simulated time [s] and the wall time it took [s]."""

    tip: FloatArray
    simulated: float
    wall: float


def rod_at_rest(body: SoftBody, pressures: FloatArray, *, payload: float = 0.0,
                gravity: tuple[float, float, float] | FloatArray = (0.0, 0.0, 9.81),
                elements: int = 30,
                duration: float = 1.5, dt: float = 1e-5, damping: float = 40.0
                ) -> RodResult:
    """Simulate the rod for ``duration`` [s] (at rest by then: ``damping`` [1/s] is about
    half the first mode's critical damping) and return its tip."""
    radius, length = body.diameter / 2, body.length
    youngs = body.bending_stiffness / (math.pi * radius**4 / 4)
    density = (body.mass - body.tip_mass) / (math.pi * radius**2 * length)
    rod = ea.CosseratRod.straight_rod(elements, np.zeros(3), np.array([0.0, 0.0, 1.0]),
                                      np.array([1.0, 0.0, 0.0]), length, radius, density,
                                      youngs_modulus=youngs, shear_modulus=youngs / 3)
    pressures = np.asarray(pressures, dtype=float)
    kappa = body.curvature(pressures)
    rod.rest_kappa[0, :], rod.rest_kappa[1, :] = kappa
    rod.rest_sigma[2, :] = body.elongation(pressures)
    simulator = _Simulator()
    simulator.append(rod)
    simulator.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,),
                                   constrained_director_idx=(0,))
    g = np.asarray(gravity, dtype=float)
    simulator.add_forcing_to(rod).using(ea.GravityForces, acc_gravity=g)
    simulator.add_forcing_to(rod).using(ea.EndpointForces, np.zeros(3),
                                        (body.tip_mass + payload) * g, ramp_up_time=0.05)
    simulator.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=damping,
                                time_step=dt)
    simulator.finalize()
    start = time.perf_counter()
    ea.integrate(ea.PositionVerlet(), simulator, duration, round(duration / dt),
                 progress_bar=False)
    return RodResult(tip=rod.position_collection[:, -1].copy(), simulated=duration,
                     wall=time.perf_counter() - start)
