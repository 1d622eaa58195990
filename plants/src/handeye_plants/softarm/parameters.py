"""Physical parameters of the simulated Bridgestone SoftArm FAS-501.

Sources: thesis chapter 6 (seed 000): table 6.1 (link lengths, joint ranges), section 6.1
(12 kg arm, 3 kg payload, ~1 kg gripper, 11-bit servo-drive units), eqs. 6.1-6.2 (chain
and sprocket, tube force law), section 6.2 (hysteresis, creep, thermal drift). Every other
number is a stated assumption, chosen so that the figures of section 6.2 come out with the
thesis's magnitudes; ``docs/plants/softarm.md`` lists them all with their reasons.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handeye_hal.arrays import FloatArray

__all__ = ["ACTIVE_BY_COUNT", "JOINTS", "JointSpec", "MuscleLaw", "axis_inertia",
           "gripper_position", "joint_positions", "link_bodies"]


@dataclass(frozen=True)
class JointSpec:
    """One joint of the arm and the link it moves.

    Attributes
    ----------
    name : str
    axis : str
        Rotation axis in the (aligned) joint frame at zero angles: "z" (vertical) or "y".
    half_range : float
        The joint moves in [-half_range, half_range] [rad] (table 6.1, read as +-).
    offset : float
        Distance from the previous joint down to this joint [m] (table 6.1 link lengths).
    link_mass : float
        Mass of the link this joint moves [kg] (sums to 11 kg, plus 1 kg gripper: 12 kg).
    link_com : float
        Depth of the link's centre of mass below this joint [m].
    link_radius : float
        Radius of the link, modelled as a solid cylinder [m].
    link_length : float
        Length of that cylinder [m].
    tube_diameter : float
        Effective diameter D of its rubbertuators before displacement [m].
    tube_length : float
        Rest length L0 of each rubbertuator [m].
    """

    name: str
    axis: str
    half_range: float
    offset: float
    link_mass: float
    link_com: float
    link_radius: float
    link_length: float
    tube_diameter: float
    tube_length: float


JOINTS: tuple[JointSpec, ...] = (
    JointSpec("j1", "z", math.radians(60), 0.00, 1.5, 0.05, 0.08, 0.10, 0.030, 0.25),
    JointSpec("j2", "y", math.radians(50), 0.10, 4.5, 0.20, 0.06, 0.41, 0.040, 0.35),
    JointSpec("j3", "y", math.radians(50), 0.41, 3.0, 0.18, 0.05, 0.37, 0.035, 0.30),
    JointSpec("j4", "y", math.radians(45), 0.37, 1.5, 0.12, 0.04, 0.27, 0.025, 0.20),
    JointSpec("j5", "z", math.radians(90), 0.27, 0.5, 0.03, 0.04, 0.06, 0.015, 0.15),
)
"""The five joints: shoulder rotation, upper arm, lower arm, wrist pitch, wrist roll."""

ACTIVE_BY_COUNT: dict[int, tuple[int, ...]] = {1: (1,), 3: (0, 1, 2), 5: (0, 1, 2, 3, 4)}
"""Default active joints (0-based) for 1, 3 or 5 joints; one joint is the upper arm (j2),
which carries the arm's weight, as the joint of figures 6.3 and 6.10."""

GRIPPER_MASS = 1.0
"""[kg] (section 6.1.3)."""
GRIPPER_DEPTH = 0.12
"""Depth of gripper and payload centre of mass below the wrist-roll joint [m] (assumed;
the fingers are about 10 cm long)."""


@dataclass(frozen=True)
class MuscleLaw:
    """Tube force law (6.2) ``T = p·D²·(a(1 − ε)² − b)`` and the joint geometry.

    ``b = 0.49·a`` makes the force vanish at ε = 0.3, the free contraction of a rubbertuator,
    beyond the working range 0 ≤ ε < 0.2 of (6.2). Tubes rest at ``eps0`` in the middle
    position, and the sprocket radius of each joint makes the contraction span
    ``eps0 ± span`` over the joint range, so a full pressure sweep (p1 from 0 to max, p2
    from max to 0) drives an unloaded joint to the ends of its range, as in figure 6.5b.
    """

    a: float = 10.0
    b: float = 4.9
    eps0: float = 0.1
    span: float = 0.1
    eps_max: float = 0.199

    def sprocket_radius(self, joint: JointSpec) -> float:
        """[m] from (6.1): the strain moves by ``span`` when θ reaches the end of the range."""
        return self.span * joint.tube_length / joint.half_range

    def contraction(self, joint: JointSpec, q: FloatArray | float
                    ) -> tuple[FloatArray, FloatArray]:
        """Contraction ratios (ε1 agonist, ε2 antagonist) at angle q [rad], clipped.

        We number the tubes so that the agonist's contraction turns the joint positive: its
        length is ``l1 = l̄ − r·θ`` and the antagonist's ``l2 = l̄ + r·θ``; that is (6.1)
        with θ = (l2 − l1)/(2r), the thesis's θ counted the other way round.
        """
        r = self.sprocket_radius(joint)
        q = np.asarray(q, dtype=float)
        e1 = np.clip(self.eps0 + r * q / joint.tube_length, 0.0, self.eps_max)
        e2 = np.clip(self.eps0 - r * q / joint.tube_length, 0.0, self.eps_max)
        return e1, e2

    def force(self, p: FloatArray | float, diameter: FloatArray | float,
              eps: FloatArray | float) -> FloatArray:
        """Tube force [N] at gauge pressure p [Pa], effective diameter [m], contraction ε."""
        eps = np.asarray(eps, dtype=float)
        return np.asarray(p) * np.asarray(diameter) ** 2 * (self.a * (1 - eps) ** 2 - self.b)

    def nominal_stiffness(self, joint: JointSpec, total_pressure: float) -> float:
        """Joint stiffness of the muscle pair at θ = 0 [N·m/rad] for p1 + p2 = total [Pa]."""
        r = self.sprocket_radius(joint)
        return (2 * self.a * joint.tube_diameter**2 * (1 - self.eps0) * total_pressure
                * r**2 / joint.tube_length)


def _cylinder_inertia(mass: float, radius: float, length: float) -> FloatArray:
    """Inertia tensor of a solid cylinder along z about its centre [kg·m²]."""
    radial = mass * (3 * radius**2 + length**2) / 12
    return np.diag([radial, radial, mass * radius**2 / 2])


def link_bodies(payload: float) -> list[tuple[float, FloatArray, FloatArray]]:
    """(mass [kg], COM (3,) [m], inertia about COM (3, 3)) of each link at zero angles.

    The arm hangs from joint 1 at the origin, along -z. The last entry holds the gripper
    and the payload as a point mass at the gripper's centre.
    """
    bodies = []
    depth = 0.0
    for joint in JOINTS:
        depth += joint.offset
        com = np.array([0.0, 0.0, -(depth + joint.link_com)])
        bodies.append((joint.link_mass, com,
                       _cylinder_inertia(joint.link_mass, joint.link_radius, joint.link_length)))
    tip = np.array([0.0, 0.0, -(depth + GRIPPER_DEPTH)])
    gripper_inertia = _cylinder_inertia(GRIPPER_MASS, 0.04, 0.10)
    bodies.append((GRIPPER_MASS + payload, tip, gripper_inertia))
    return bodies


def joint_positions() -> FloatArray:
    """Position of each joint at zero angles, shape (5, 3) [m]."""
    depth = np.cumsum([j.offset for j in JOINTS])
    return np.column_stack([np.zeros(5), np.zeros(5), -depth])


def axis_inertia(joint_index: int, payload: float) -> float:
    """Inertia [kg·m²] about joint ``joint_index``'s axis of everything it moves, at zero angles."""
    axis = np.array([0.0, 0.0, 1.0]) if JOINTS[joint_index].axis == "z" else np.array([0, 1.0, 0])
    origin = joint_positions()[joint_index]
    bodies = link_bodies(payload)
    moved = bodies[joint_index:]
    total = 0.0
    for mass, com, inertia in moved:
        lever = np.cross(com - origin, axis)
        total += float(axis @ inertia @ axis + mass * lever @ lever)
    return total


def gripper_position(q_full: FloatArray) -> FloatArray:
    """Position of the gripper's centre in the base frame [m], shape (3,), for all five
    joint angles ``q_full`` (shape (5,), rad; locked joints at 0).

    Every link hangs straight down its joint frame's z axis, so only the frames' columns
    are needed: a z rotation turns columns x, y; a y rotation turns x and z; the point moves
    along the current z column by each link's offset (plain floats: this runs every tick).
    """
    x, y, z = [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]  # rotation matrix columns
    point = [0.0, 0.0, 0.0]
    for joint, angle in zip(JOINTS, q_full, strict=True):
        for k in range(3):
            point[k] -= joint.offset * z[k]
        c, s = math.cos(angle), math.sin(angle)
        if joint.axis == "z":
            x, y = [c * a + s * b for a, b in zip(x, y, strict=True)], \
                [c * b - s * a for a, b in zip(x, y, strict=True)]
        else:
            x, z = [c * a - s * b for a, b in zip(x, z, strict=True)], \
                [s * a + c * b for a, b in zip(x, z, strict=True)]
    return np.array([p - GRIPPER_DEPTH * k for p, k in zip(point, z, strict=True)])
