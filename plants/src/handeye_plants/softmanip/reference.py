"""The exact planar elastica of the body at rest: the reference for the chain's accuracy.

For loads and a bend in one plane (x, z), the body at rest solves a boundary-value
problem in its reference arc length s ∈ [0, L] (``scipy.integrate.solve_bvp``):

* ``dθ/ds = κ₀ + m/EI``: the bend θ (from z towards x) follows the rest curvature κ₀
  (about y, from the chambers) plus the internal moment;
* ``dr/ds = λ·(sin θ, cos θ)``: the chambers stretch the body by λ = 1 + ε;
* ``dn/ds = −f``, ``dm/ds = −(dr/ds × n)``: n is the force of all loads beyond s
  (gravity f per length, and the tip's weight), m their moment about r(s);
* clamped at the base (θ = 0, r = 0), free at the tip (m = 0, n = tip weight).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_bvp

from handeye_hal.arrays import FloatArray
from handeye_plants.softmanip.body import SoftBody

__all__ = ["planar_tip"]


def planar_tip(body: SoftBody, pressures: FloatArray, gravity: tuple[float, float],
               payload: float = 0.0) -> FloatArray:
    """Tip (x, z) [m] at rest for chamber pressures whose curvature lies about y (the x-z
    plane; e.g. chamber 1 alone) and gravity (g_x, g_z) [m/s²] in that plane."""
    pressures = np.asarray(pressures, dtype=float)
    kappa = body.curvature(pressures)
    if abs(kappa[0]) > 1e-9 * (1.0 + abs(kappa[1])):
        raise ValueError("the pressures bend the body out of the x-z plane")
    k0, stretch = float(kappa[1]), 1.0 + body.elongation(pressures)
    g = np.asarray(gravity, dtype=float)
    per_length = g * (body.mass - body.tip_mass) / body.length
    tip_force = g * (body.tip_mass + payload)

    def rates(s: FloatArray, y: FloatArray) -> FloatArray:
        theta, _, _, m, nx, nz = y
        dx, dz = stretch * np.sin(theta), stretch * np.cos(theta)
        ones = np.ones_like(s)
        return np.vstack([k0 + m / body.bending_stiffness, dx, dz, -(dz * nx - dx * nz),
                          -per_length[0] * ones, -per_length[1] * ones])

    def ends(base: FloatArray, tip: FloatArray) -> FloatArray:
        return np.array([base[0], base[1], base[2], tip[3], tip[4] - tip_force[0],
                         tip[5] - tip_force[1]])

    s = np.linspace(0.0, body.length, 200)
    guess = np.zeros((6, s.size))
    guess[0], guess[2] = k0 * s, stretch * s  # the unloaded bend's angle; straight reach
    guess[4], guess[5] = tip_force[0], tip_force[1]
    solution = solve_bvp(rates, ends, s, guess, tol=1e-8, max_nodes=100_000)
    if not solution.success:
        raise RuntimeError(f"the planar elastica did not converge: {solution.message}")
    return np.array([solution.y[1, -1], solution.y[2, -1]])
