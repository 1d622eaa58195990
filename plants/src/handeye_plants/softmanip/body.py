"""The silicone body: geometry, stiffness, chambers, and the pseudo-rigid-body chain.

Seed 003 (section III-A) gives the robot's size (ϕ 13 mm × 67 mm), material (Ecoflex
00-50), mass (20 g), three chambers at 120° each wound with a 1 mm-pitch Kevlar helix
(so a chamber lengthens and does not balloon) and the loads. It gives no stiffness,
chamber size or pressure: the values below are chosen, and docs/plants/soft-manipulator.md
says why (the effective modulus from the horizontal sag the paper's figure 8 shows, the
chambers from the body's cross-section, the pressure range from a > 90° bend).

The body is a chain of ``segments`` rigid links joined by joints that bend about two axes
and twist (the pseudo-rigid-body model). With joints at the segments' middles,
``(k + ½)·ℓ`` from the base, each of stiffness ``EI/ℓ``, the chain's tip deflection under
a tip load is ``(1/3 − 1/(12 N²))·PL³/EI``: 0.4 % off the beam's ``PL³/3EI`` for N = 8.
At rest it stays within 0.5 mm of the exact elastica (:mod:`.reference`, tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["SoftBody", "chain_poses", "joint_rotation"]


@dataclass(frozen=True)
class SoftBody:
    """The body's parameters (SI) and the quantities derived from them.

    Attributes
    ----------
    length, diameter : float
        [m] (seed 003: 67 mm, 13 mm).
    mass : float
        The whole robot [kg] (20 g), ``tip_mass`` of it at the tip (camera and LEDs).
    tip_mass : float
        [kg]
    bending_stiffness : float
        EI of the section [N·m²] (chosen: 6e-4, an effective modulus of 0.83 MPa over the
        net section; see the module docstring).
    axial_stiffness : float
        EA [N] (the same modulus over the net area).
    chamber_diameter, chamber_offset : float
        Each chamber's bore and its centre's distance from the axis [m].
    twist_per_pressure : float
        Tip twist about the axis per pascal of summed chamber pressure [rad/Pa]: the
        Kevlar helix unwinding as the chambers lengthen.
    damping_ratio : float
        Damping of the first bending mode [1]: silicone's loss factor of about 0.3 is
        ζ ≈ 0.15, whatever the payload (see :meth:`damping_time`).
    segments : int
        Rigid links of the chain.
    """

    length: float = 0.067
    diameter: float = 0.013
    mass: float = 0.020
    tip_mass: float = 0.002
    bending_stiffness: float = 6e-4
    axial_stiffness: float = 70.0
    chamber_diameter: float = 0.0045
    chamber_offset: float = 0.0036
    twist_per_pressure: float = math.radians(10.0) / 300e3
    damping_ratio: float = 0.15
    segments: int = 8

    @property
    def segment_length(self) -> float:
        return self.length / self.segments

    @property
    def chamber_area(self) -> float:
        return math.pi * self.chamber_diameter**2 / 4

    @property
    def chamber_angles(self) -> FloatArray:
        """Angular position of chambers 1-3 about the axis [rad], from the x axis."""
        return np.radians([0.0, 120.0, 240.0])

    @property
    def joint_stiffness(self) -> float:
        """Bending stiffness of one joint [N·m/rad]."""
        return self.bending_stiffness / self.segment_length

    def first_mode(self, payload: float) -> float:
        """The first bending mode [rad/s] with ``payload`` at the tip: a cantilever of tip
        stiffness 3EI/L³ carrying its tip mass and 33/140 of its own (Rayleigh)."""
        moving = 33 / 140 * (self.mass - self.tip_mass) + self.tip_mass + payload
        return math.sqrt(3 * self.bending_stiffness / self.length**3 / moving)

    def damping_time(self, payload: float) -> float:
        """Stiffness-proportional damping D = τ·k of every joint [s], τ = 2ζ/ω₁: the first
        mode damped by ``damping_ratio``, the higher ones more (silicone's damping does
        not fall with frequency, so a heavier tip rings as long, not longer)."""
        return 2 * self.damping_ratio / self.first_mode(payload)

    def curvature(self, pressures: FloatArray) -> FloatArray:
        """Rest curvature (κx, κy) [1/m] of the unloaded body at chamber pressures [Pa].

        A chamber's pressure pushes its end caps apart with ``p·A``; off the axis by
        ``r``, the force bends the body away from the chamber: a moment
        ``M = Σ p·A·r·(sin φ, −cos φ)`` about (x, y), and ``κ = M/EI`` (constant along the
        body: piecewise-constant curvature without load).
        """
        force = np.asarray(pressures, dtype=float) * self.chamber_area * self.chamber_offset
        phi = self.chamber_angles
        moment = np.array([force @ np.sin(phi), -(force @ np.cos(phi))])
        return moment / self.bending_stiffness

    def elongation(self, pressures: FloatArray) -> float:
        """Axial strain [1] from the chambers' summed end-cap forces."""
        return float(np.sum(pressures) * self.chamber_area / self.axial_stiffness)

    def twist(self, pressures: FloatArray) -> float:
        """Tip twist about the axis [rad]."""
        return float(np.sum(pressures) * self.twist_per_pressure)

    def link_masses(self, payload: float) -> FloatArray:
        """Mass of each rigid link [kg]: the body spread along it, camera and payload on
        the last one (which reaches from the last joint to the tip, half a segment)."""
        body = (self.mass - self.tip_mass) / self.length
        lengths = np.full(self.segments, self.segment_length)
        lengths[-1] = self.segment_length / 2
        masses = body * lengths
        masses[-1] += self.tip_mass + payload
        return masses


def joint_rotation(ax: float, ay: float, az: float) -> FloatArray:
    """R = Rx(ax)·Ry(ay)·Rz(az) (3, 3): one joint's two bends and its twist, in order."""
    cx, sx, cy, sy = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay)
    bend = np.array([[cy, 0.0, sy], [sx * sy, cx, -sx * cy], [-cx * sy, sx, cx * cy]])
    cz, sz = math.cos(az), math.sin(az)
    return bend @ np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])


def chain_poses(body: SoftBody, angles: FloatArray, stretch: float = 0.0
                ) -> tuple[FloatArray, FloatArray]:
    """Positions of the base, every joint and the tip (segments + 2, 3) [m] in the base
    frame, and the tip's rotation (3, 3), for joint angles (segments, 3) [rad] (x bend,
    y bend, twist per joint) and axial strain ``stretch``."""
    step = body.segment_length * (1.0 + stretch)
    rotation = np.eye(3)
    points = [np.zeros(3), np.array([0.0, 0.0, step / 2])]
    for k, (ax, ay, az) in enumerate(np.asarray(angles, dtype=float).reshape(-1, 3)):
        rotation = rotation @ joint_rotation(ax, ay, az)
        reach = step if k < body.segments - 1 else step / 2
        points.append(points[-1] + rotation[:, 2] * reach)
    return np.array(points), rotation
